"""`mmtrack course build --out DIR`: a course's hand-outs, built from this repository.

The instructor's solutions live outside the student notebooks and the installed package, in
`course/solutions/NN_<function>.py`: each is the code of notebook NN's exercise cell with the
answer between nbgrader's markers `### BEGIN SOLUTION` and `### END SOLUTION`. The build writes

    DIR/student/NN_*.ipynb          the notebooks to hand out: outputs cleared, each exercise cell
                                    (one per exercise of the notebook) its solution with the answer
                                    replaced by `raise NotImplementedError`, each exercise's and
                                    written question's grading terms those of the course file
                                    (`mmtrack.course.terms`)
    DIR/instructor/notebooks/       the same notebooks with the solutions in their exercise cells
    DIR/instructor/solutions/       the solution files
    DIR/instructor/instructors.md   the instructor's notes (docs/instructors.md)
    DIR/autograder/NAME/            Gradescope's bundle of the course file's assignment NAME, zipped as
    DIR/autograder-NAME.zip         DIR/autograder-NAME.zip: setup.sh, run_autograder, mmtrack's wheel
                                    (`wheels/`, built from the source), the project's locks (`requirements/`),
                                    `course.yaml` (the course file) and its checker files, `assignment`
                                    (NAME), `hidden/` (its exercises' hidden cases, from `hidden/` beside
                                    the course file: only here) and `seed`, the base of the per-student
                                    seeds, if given
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

import nbformat
from nbconvert.preprocessors import ClearOutputPreprocessor

from mmtrack.course.course_file import Assignment, Course, CourseFileError, Exercise, load_course
from mmtrack.course.exercises.registry import EXERCISE_TAG
from mmtrack.course.hidden import HiddenError, check_hidden, hidden_path
from mmtrack.course.terms import SyncError, defines, sync_notebook

BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
PLACEHOLDER = 'raise NotImplementedError("your code here")'
# What building the wheel needs.
SOURCE_FILES = ("pyproject.toml", "README.md", "LICENSE", "mmtrack", "data", "notebooks", "requirements")
PACKAGE_COURSE_FILES = ("course/__init__.py", "course/course.yaml")  # mmtrack.course.default: no solutions, no hidden


class CourseError(ValueError):
    """The course repository cannot be built as it is (message: `<field>: <reason>`)."""


def strip_solution(code: str) -> str:
    """The student's version of a solution: each marked answer becomes `raise NotImplementedError`."""
    out: list[str] = []
    indent = None  # the BEGIN marker's, inside an answer
    for line in code.splitlines(keepends=True):
        marker = line.strip()
        if marker == BEGIN and indent is None:
            indent = line[: len(line) - len(line.lstrip())]
            out.append(indent + PLACEHOLDER + "\n")
        elif marker == END and indent is not None:
            indent = None
        elif marker in (BEGIN, END):
            raise CourseError(f"solution: {marker!r} out of place (the markers come in BEGIN, END pairs)")
        elif indent is None:
            out.append(line)
    if indent is not None:
        raise CourseError(f"solution: {BEGIN!r} without {END!r}")
    return "".join(out)


def solution_path(source: Path, ex: Exercise) -> Path:
    return Path(source) / "course" / "solutions" / f"{ex.notebook}_{ex.function}.py"


def _notebook(path: Path, exercise_code: dict[str, str] | None, course: Course) -> nbformat.NotebookNode:
    """The notebook at `path`, outputs cleared, each exercise cell's code replaced by the code given
    for the function it defines (`exercise_code`: function -> code), the course's grading terms in its
    markdown (`mmtrack.course.terms`)."""
    notebook = nbformat.read(path, as_version=4)
    ClearOutputPreprocessor().preprocess(notebook, {})
    if exercise_code is not None:
        cells = [c for c in notebook.cells if EXERCISE_TAG in c.metadata.get("tags", [])]
        if len(cells) != len(exercise_code):
            raise CourseError(f"--source: {path} has {len(cells)} cells tagged `{EXERCISE_TAG}`, "
                              f"not {len(exercise_code)} (one per exercise: {', '.join(exercise_code)})")
        for function, code in exercise_code.items():
            matches = [c for c in cells if defines(c.source, function)]
            if len(matches) != 1:
                raise CourseError(f"--source: {path}: {len(matches)} cells tagged `{EXERCISE_TAG}` define "
                                  f"`{function}`, not one")
            matches[0].source = code.rstrip("\n")
    try:
        sync_notebook(notebook, path.name, course)
    except SyncError as e:
        raise CourseError(f"--source: {e}") from None
    return notebook


def _solutions(source: Path, course: Course, notebooks: list[Path]) -> dict[Path, dict[str, Path]]:
    """notebook -> function -> its solution file, for every exercise of the course; a CourseError
    naming the assignment's notebook or the solution that is missing."""
    names = {p.name: p for p in notebooks}
    solutions: dict[Path, dict[str, Path]] = {}
    for a in course.assignments:
        if a.notebook not in names:
            raise CourseError(f"{course.path}: assignments.{a.name}.notebook: {source / 'notebooks' / a.notebook}: "
                              "missing")
        for ex in a.exercises:
            if not solution_path(source, ex).is_file():
                raise CourseError(f"--source: {solution_path(source, ex)}: missing (the solution of {a.notebook})")
            solutions.setdefault(names[a.notebook], {})[ex.function] = solution_path(source, ex)
    return solutions


def _copy(src: Path, dst: Path) -> None:
    if src.is_dir():
        shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
    else:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)


def build_wheel(source: Path, out: Path) -> Path:
    """mmtrack's wheel built from a copy of `source`'s package files (the source folder stays as it was),
    written into `out`; a CourseError with pip's last lines if the build fails."""
    with tempfile.TemporaryDirectory() as tmp:
        for name in (*SOURCE_FILES, *PACKAGE_COURSE_FILES):
            _copy(source / name, Path(tmp) / name)
        run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--wheel-dir", str(out),
                              tmp], capture_output=True, text=True)
    wheels = sorted(out.glob("mmtrack_drake-*.whl"))
    if run.returncode != 0 or len(wheels) != 1:
        raise CourseError(f"--source: building mmtrack's wheel failed: {(run.stderr or run.stdout).strip()[-500:]}")
    return wheels[0]


def _bundle(bundle: Path, wheel: Path, source: Path, course: Course, assignment: Assignment,
            seed: int | None) -> None:
    """One assignment's Gradescope bundle in `bundle` (see the module docstring)."""
    for name in ("setup.sh", "run_autograder"):
        _copy(Path(str(resources.files("mmtrack.course") / "autograder" / name)), bundle / name)
        (bundle / name).chmod(0o755)
    _copy(wheel, bundle / "wheels" / wheel.name)
    _copy(source / "requirements", bundle / "requirements")
    shutil.copy2(course.path, bundle / "course.yaml")
    for path in assignment.checker_files:
        _copy(path, bundle / path.relative_to(course.path.parent.resolve()))
    (bundle / "assignment").write_text(f"{assignment.name}\n")
    (bundle / "hidden").mkdir()
    for ex in assignment.exercises:
        if ex.hidden_checks:
            shutil.copy2(hidden_path(course.hidden_dir, ex), bundle / "hidden")
    if seed is not None:
        (bundle / "seed").write_text(f"{seed}\n")


def _check_bundles(course: Course) -> None:
    """The course's hidden cases match their counts, and its checker files can travel with the course file."""
    try:
        check_hidden(course.hidden_dir, course.exercises, f"{course.path}: hidden")
    except HiddenError as e:
        raise CourseError(str(e)) from None
    for a in course.assignments:
        for path in a.checker_files:
            if not path.is_relative_to(course.path.parent.resolve()):
                raise CourseError(f"{course.path}: assignments.{a.name}: checker {path}: outside the course file's "
                                  "folder, so the bundle cannot carry it")


def build_course(source: Path, out: Path, seed: int | None = None, force: bool = False,
                 course_file: Path | None = None) -> None:
    """Write the student notebooks, the instructor's notebooks, solutions and notes, and a Gradescope
    bundle per assignment of the course file (default: the source's course/course.yaml) into `out`
    (see the module docstring)."""
    from mmtrack.core.atomic import atomic_dir

    source = Path(source)
    notebooks = sorted((source / "notebooks").glob("*.ipynb"))
    if not notebooks:
        raise CourseError(f"--source: no notebooks/*.ipynb in {source}")
    for name in (*SOURCE_FILES, *PACKAGE_COURSE_FILES, "docs/instructors.md"):
        if not (source / name).exists():
            raise CourseError(f"--source: {source / name}: missing")
    try:
        course = load_course(course_file or source / "course" / "course.yaml")
    except CourseFileError as e:
        raise CourseError(str(e)) from None
    solutions = _solutions(source, course, notebooks)
    _check_bundles(course)
    with atomic_dir(out, "replace" if force else "error") as tmp:
        for d in ("student", "instructor/notebooks", "instructor/solutions"):
            (tmp / d).mkdir(parents=True)
        for path in notebooks:
            codes = {f: p.read_text() for f, p in solutions[path].items()} if path in solutions else None
            student = None if codes is None else {f: strip_solution(code) for f, code in codes.items()}
            nbformat.write(_notebook(path, student, course), tmp / "student" / path.name)
            nbformat.write(_notebook(path, codes, course), tmp / "instructor" / "notebooks" / path.name)
        for files in solutions.values():
            for path in files.values():
                shutil.copy2(path, tmp / "instructor" / "solutions" / path.name)
        shutil.copy2(source / "docs" / "instructors.md", tmp / "instructor" / "instructors.md")
        wheel = build_wheel(source, tmp / "wheel")
        for a in course.assignments:
            bundle = tmp / "autograder" / a.name
            _bundle(bundle, wheel, source, course, a, seed)
            shutil.make_archive(str(tmp / f"autograder-{a.name}"), "zip", root_dir=bundle)
        shutil.rmtree(tmp / "wheel")
