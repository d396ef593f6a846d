"""`mmtrack course build`: student notebooks without solutions that run and grade as "not
implemented", instructor notebooks whose solutions pass every exercise, a Gradescope bundle whose
run_autograder writes a valid results.json."""
import json
import os
import shutil
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import jsonschema
import nbformat
import pytest

from mmtrack.course.build import BEGIN, END, CourseError, strip_solution
from mmtrack.course.course_file import default_course
from mmtrack.course.exercises.registry import EXERCISE_TAG, EXERCISES
from mmtrack.course.grade import student_seed

ROOT = Path(__file__).resolve().parent.parent
HIDDEN = [e for e in EXERCISES if e.hidden_checks]
COURSE = default_course()  # the repository's course/course.yaml


def mmtrack(*args, cwd=ROOT, env=None):
    return subprocess.run([sys.executable, "-m", "mmtrack.app.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=env)


@pytest.fixture(scope="module")
def course(tmp_path_factory):
    out = tmp_path_factory.mktemp("build") / "course"
    run = mmtrack("course", "build", "--out", str(out), "--seed", "11")
    assert run.returncode == 0, run.stderr
    return out


def tagged(path):
    """The notebook's exercise cells' code, in order."""
    return [c.source for c in nbformat.read(path, as_version=4).cells if EXERCISE_TAG in c.metadata.get("tags", [])]


def test_layout(course):
    names = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert sorted(p.name for p in (course / "student").iterdir()) == names
    assert sorted(p.name for p in (course / "instructor" / "notebooks").iterdir()) == names
    assert (course / "instructor" / "instructors.md").read_text() == (ROOT / "docs" / "instructors.md").read_text()
    assert len(list((course / "instructor" / "solutions").glob("*.py"))) == len(EXERCISES)
    assignments = [a.name for a in COURSE.assignments]
    assert assignments == [p.stem for p in sorted((ROOT / "notebooks").glob("*.ipynb")) if p.stem != "07_studies"]
    assert sorted(p.name for p in (course / "autograder").iterdir()) == assignments  # one bundle each
    assert sorted(p.name for p in course.glob("autograder-*.zip")) == [f"autograder-{n}.zip" for n in assignments]
    for a in COURSE.assignments:
        bundle = course / "autograder" / a.name
        assert os.access(bundle / "setup.sh", os.X_OK) and os.access(bundle / "run_autograder", os.X_OK)
        assert (bundle / "seed").read_text() == "11\n"
        assert len(list((bundle / "wheels").glob("mmtrack_drake-*.whl"))) == 1
        assert (bundle / "assignment").read_text() == f"{a.name}\n"
        assert (bundle / "course.yaml").read_text() == COURSE.path.read_text()
        assert sorted(p.name for p in (bundle / "hidden").iterdir()) == sorted(
            f"{e.function}.py" for e in a.exercises if e.hidden_checks)  # its own exercises' only
        with zipfile.ZipFile(course / f"autograder-{a.name}.zip") as z:
            assert {"setup.sh", "run_autograder", "course.yaml", "assignment", "requirements/py3.11.txt"} <= set(
                z.namelist())
    for script in ("setup.sh", "run_autograder"):
        assert subprocess.run(["bash", "-n", bundle / script]).returncode == 0
    setup = (bundle / "setup.sh").read_text()
    # exactly the lock's versions, never pyproject's ranges (tests/test_autograder_bundle.py installs it)
    assert '"${pip[@]}" --requirement "$lock"' in setup and "--no-deps" in setup
    assert (bundle / "requirements" / "py3.11.txt").read_text() == (ROOT / "requirements" / "py3.11.txt").read_text()
    assert "mmtrack.model.arms --prepare" in (bundle / "setup.sh").read_text()
    assert '--hidden "$root/source/hidden"' in (bundle / "run_autograder").read_text()


def answer_lines(code):
    """The lines of a solution's answers (between the markers), but its imports: the library's names are no
    answer, and the notebooks import them too."""
    inside, lines = False, []
    for line in code.splitlines():
        if line.strip() in (BEGIN, END):
            inside = line.strip() == BEGIN
        elif inside and line.strip() and not line.strip().startswith(("import ", "from ")):
            lines.append(line.strip())
    return lines


def test_no_solution_reaches_the_students(course):
    solutions = sorted((ROOT / "course" / "solutions").glob("*.py"))
    answers = [line for path in solutions for line in answer_lines(path.read_text())]
    assert len(answers) >= len(EXERCISES)
    for path in (course / "student").iterdir():
        nb = nbformat.read(path, as_version=4)
        assert all(c.get("outputs", []) == [] for c in nb.cells)
        if not any(EXERCISE_TAG in c.metadata.get("tags", []) for c in nb.cells):
            continue  # a notebook without an exercise (07_studies)
        assert tagged(path) == tagged(ROOT / "notebooks" / path.name)  # the placeholder, as committed
        assert not any(line in path.read_text() for line in answers), path
    bundle = course / "autograder"
    for a in COURSE.assignments:  # the wheel's course folder: its course file alone
        (wheel,) = (bundle / a.name / "wheels").glob("*.whl")
        with zipfile.ZipFile(wheel) as z:
            assert sorted(n for n in z.namelist() if n.startswith("mmtrack/course/default/")) == [
                "mmtrack/course/default/__init__.py", "mmtrack/course/default/course.yaml"]
    assert not any(p.name == s.name for p in bundle.rglob("*.py") for s in solutions)
    assert tagged(course / "instructor" / "notebooks" / "03_footprint_planner.ipynb")[0] == (
        (ROOT / "course" / "solutions" / "03_superellipse.py").read_text().rstrip("\n"))


def hidden_lines():
    """The lines that make up the hidden cases (their inputs and descriptions): each module's lines but its
    imports, definitions, docstrings' first lines and short ones, less those that also appear in mmtrack.course
    (its resources, as installed): each module must keep at least two."""
    package = "\n".join(p.read_text(errors="replace") for p in Path(str(resources.files("mmtrack.course"))).rglob("*")
                        if p.is_file() and p.suffix != ".pyc")
    lines = set()
    for path in (ROOT / "course" / "hidden").glob("*.py"):
        own = {line.strip() for line in path.read_text().splitlines() if len(line.strip()) > 12
               and not line.strip().startswith(("from ", "import ", '"""', "def "))}
        assert len(own - {line for line in own if line in package}) >= 2, f"{path.name}: its cases are in the package"
        lines |= {line for line in own if line not in package}
    return lines


def test_no_hidden_case_reaches_the_students(course):
    """The hidden cases are in the bundle only: not in the student notebooks nor in mmtrack.course's resources."""
    lines = hidden_lines()
    students = [p.read_text() for p in (course / "student").iterdir()]
    assert not [line for line in lines if any(line in text for text in students)]
    bundled = "\n".join(p.read_text() for p in (course / "autograder").glob("*/hidden/*.py"))
    assert all(line in bundled for line in lines)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel students install, built from this checkout, unpacked."""
    out = tmp_path_factory.mktemp("wheel")
    built = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out),
                            str(ROOT)], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    (whl,) = out.glob("mmtrack_drake-*.whl")
    with zipfile.ZipFile(whl) as z:
        z.extractall(out / "unpacked")
        return out / "unpacked", z.namelist()


def test_the_installed_package_has_no_hidden_case_and_cannot_import_one(wheel):
    unpacked, names = wheel
    assert "mmtrack/course/exercises/superellipse.py" in names and "mmtrack/course/hidden.py" in names  # the loader
    assert not [n for n in names if "/hidden/" in n or n.startswith(("course/", "mmtrack/course/hidden/"))]
    lines = hidden_lines()
    for name in names:
        text = (unpacked / name).read_text(errors="replace")
        assert not any(line in text for line in lines), name
    # Every module of the installed package, imported from the wheel: none draws cases the way a hidden module does.
    probe = ("import importlib, pkgutil, sys; sys.path.insert(0, sys.argv[1]); import mmtrack; "
             "assert mmtrack.__file__.startswith(sys.argv[1]), mmtrack.__file__; "
             "names = [m.name for m in pkgutil.walk_packages(mmtrack.__path__, 'mmtrack.') "
             "         if '.course' in m.name and not m.name.endswith('__main__')]; "
             "print(len(names)); "
             "print([n for n in names if callable(getattr(importlib.import_module(n), 'cases', None))])")
    run = subprocess.run([sys.executable, "-c", probe, str(unpacked)], capture_output=True, text=True, cwd=unpacked)
    assert run.returncode == 0, run.stderr
    count, with_cases = run.stdout.split("\n")[:2]
    assert int(count) >= 15 and with_cases == "[]"


def test_student_notebooks_grade_as_not_implemented(course):
    run = mmtrack("grade", str(course / "student"), "--format", "json")
    assert run.returncode == 1, run.stderr
    (student,) = json.loads(run.stdout)["students"]
    assert student["score"] == 0 and len(student["exercises"]) == len(EXERCISES)
    assert {e["status"] for e in student["exercises"]} == {"not implemented"}


def run_autograder(bundle, submission, tmp_path):
    """The bundle's run_autograder in Gradescope's layout under AUTOGRADER, on `submission`: its results.json,
    checked against the schema."""
    root = tmp_path / "autograder"
    (root / "results").mkdir(parents=True)
    (root / "source").symlink_to(bundle)
    (root / "venv").symlink_to(Path(sys.executable).parent.parent)
    (root / "submission").symlink_to(submission)
    (root / "submission_metadata.json").write_text(json.dumps({"users": [{"id": 4242, "name": "Ada", "email": "a@b"}]}))
    run = subprocess.run(["bash", str(bundle / "run_autograder")], capture_output=True, text=True,
                         env={**os.environ, "AUTOGRADER": str(root)})
    assert run.returncode == 0, run.stderr
    results = json.loads((root / "results" / "results.json").read_text())
    schema = json.loads((resources.files("mmtrack.course") / "gradescope_results.schema.json").read_text())
    jsonschema.validate(results, schema)
    return results


def test_run_autograder_grades_exactly_its_assignment_hidden_checks_too(course, tmp_path):
    """03's bundle on all the instructor's notebooks: 03's two exercises, full marks, the hidden checks as tests
    of their own (after_published); nothing of the other notebooks."""
    results = run_autograder(course / "autograder" / "03_footprint_planner", course / "instructor" / "notebooks",
                             tmp_path)
    names = [t["name"] for t in results["tests"]]
    centroid = "03 add_centroid_constraint: the centroid constraint (12b) in a MathematicalProgram"
    assert names == ["03 superellipse: super-ellipse F_l(b)", "03 superellipse: super-ellipse F_l(b), hidden checks",
                     centroid, f"{centroid}, hidden checks"]
    assert results["score"] == 20 and {t["status"] for t in results["tests"]} == {"passed"}
    assert [t.get("visibility") for t in results["tests"]] == [None, "after_published"] * 2
    assert sum(t["max_score"] for t in results["tests"]) == pytest.approx(20)
    assert f"Seed of your checks: {student_seed(11, '4242')}." in results["output"]


def test_a_notebook_uploaded_to_another_assignment_earns_nothing(course, tmp_path):
    """Notebook 00, solved, uploaded to 03's assignment: both of 03's exercises not found, 0 of 20 points."""
    submission = tmp_path / "upload"
    submission.mkdir()
    shutil.copy2(course / "instructor" / "notebooks" / "00_world_and_team.ipynb", submission)
    results = run_autograder(course / "autograder" / "03_footprint_planner", submission, tmp_path)
    assert results["score"] == 0 and [t["max_score"] for t in results["tests"]] == [10, 10]
    for test, function in zip(results["tests"], ("superellipse", "add_centroid_constraint")):
        assert f"not found: your submission defines no `{function}`; assignment 03_footprint_planner grades" in (
            test["output"]), test


def test_an_existing_output_needs_force(course):
    run = mmtrack("course", "build", "--out", str(course))
    assert run.returncode == 2 and run.stderr.startswith("mmtrack: error: --out: ") and "--force" in run.stderr


def test_strip_solution_keeps_the_indentation_and_checks_the_markers():
    code = "def f(x):\n    \"\"\"Doc.\"\"\"\n    ### BEGIN SOLUTION\n    return x\n    ### END SOLUTION\n"
    assert strip_solution(code) == ("def f(x):\n    \"\"\"Doc.\"\"\"\n"
                                    "    raise NotImplementedError(\"your code here\")\n")
    for broken in ("### BEGIN SOLUTION\nx = 1\n", "x = 1\n### END SOLUTION\n",
                   "### BEGIN SOLUTION\n### BEGIN SOLUTION\n"):
        with pytest.raises(CourseError):
            strip_solution(broken)


@pytest.mark.slow
def test_student_notebooks_run_under_nbval(course):
    """The hand-outs as students run them: every cell, in short mode, with the exercises unsolved."""
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "--nbval-lax", "--nbval-current-env",
                          "-p", "no:randomly", "-p", "no:cacheprovider", str(course / "student")],
                         cwd=course, capture_output=True, text=True, env={**os.environ, "MMTRACK_SHORT": "1"})
    assert run.returncode == 0, run.stdout[-3000:]


@pytest.mark.parametrize("course_file, error", [
    ("assignments:\n  hw9:\n    notebook: 09_nothing.ipynb\n    exercises:\n      superellipse:\n"
     "        checker: mmtrack.course.exercises.superellipse:check_superellipse\n",
     "assignments.hw9.notebook: "),
    ("assignments:\n  hw1:\n    notebook: 03_footprint_planner.ipynb\n    exercises:\n      superellipse:\n"
     "        checker: mmtrack.course.exercises.superellipse:check_superellipse\n        points: 0\n",
     "assignments.hw1.exercises.superellipse.points: must be positive, got 0"),
])
def test_a_bad_course_file_stops_the_build_in_one_line(tmp_path, course_file, error):
    (tmp_path / "course.yaml").write_text(course_file)
    run = mmtrack("course", "build", "--out", str(tmp_path / "out"), "--course", str(tmp_path / "course.yaml"))
    assert run.returncode == 2 and run.stderr.startswith(f"mmtrack: error: {tmp_path / 'course.yaml'}: {error}")
    assert run.stderr.count("\n") == 1 and not (tmp_path / "out").exists(), run.stderr


def test_the_notebooks_handed_out_state_the_builds_course_file(tmp_path):
    """An instructor's own course file (03 alone, 7 points, 30 s): the notebooks the build hands out say so, and
    an exercise it does not grade says nothing of grading."""
    text = (ROOT / "course" / "course.yaml").read_text()
    own = text[text.index("  03_footprint_planner:"):text.index("  04_collision_cost_ik:")].replace("points: 10",
                                                                                                   "points: 7", 1)
    (tmp_path / "course.yaml").write_text(f"settings:\n  timeout_s: 30\nassignments:\n{own}")
    shutil.copytree(ROOT / "course" / "hidden", tmp_path / "hidden")
    run = mmtrack("course", "build", "--out", str(tmp_path / "out"), "--course", str(tmp_path / "course.yaml"))
    assert run.returncode == 0, run.stderr
    for folder in ("student", "instructor/notebooks"):
        cells = nbformat.read(tmp_path / "out" / folder / "03_footprint_planner.ipynb", as_version=4).cells
        superellipse, centroid = [c.source for c in cells if c.source.startswith("## Exercise")]
        assert "- **7 points**" in superellipse and "- **10 points**" in centroid
        assert "- **Limits**: 30 s and 2048 MB" in superellipse
        assert "**5 points**, graded by hand" in next(c.source for c in cells if c.source.startswith("## Written"))
        (exercise,) = [c.source for c in nbformat.read(tmp_path / "out" / folder / "00_world_and_team.ipynb",
                                                       as_version=4).cells if c.source.startswith("## Exercise")]
        assert "GRADING TERMS" not in exercise and exercise.endswith("says what is wrong.")
