"""What the notebooks tell students about grading (`mmtrack.course.terms`, `mmtrack course sync-notebooks`),
and the written answers collected per student (`mmtrack course collect-written`)."""
import re
import shutil
from pathlib import Path

import nbformat
import pytest

from mmtrack.app.cli import main
from mmtrack.course.course_file import CourseFileError, load_course
from mmtrack.course.terms import (
    ANSWER_PLACEHOLDER,
    ANSWER_TAG,
    BEGIN,
    QUESTION_TAG,
    SyncError,
    grading_terms,
    sync_notebook,
    sync_notebooks,
)

ROOT = Path(__file__).resolve().parent.parent
COURSE_FILE = ROOT / "course" / "course.yaml"  # the repository's, whichever copy of mmtrack is installed
NB03 = ROOT / "notebooks" / "03_footprint_planner.ipynb"
QUESTION = "superellipse_level_sets"


def run(capsys, *args):
    """`mmtrack ARGS` in this process: exit status, stdout, stderr."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_notebooks_state_the_course_files_terms():
    """Every exercise's markdown ends with its terms from course/course.yaml: run `mmtrack course sync-notebooks`
    after editing the course file."""
    assert sync_notebooks(load_course(COURSE_FILE), ROOT / "notebooks", check=True) == []


def test_terms_follow_the_course_file(tmp_path, capsys):
    """Points changed in a copy of the course file: --check names the notebook, a sync writes the new terms."""
    shutil.copytree(ROOT / "notebooks", tmp_path / "notebooks")
    (tmp_path / "course").mkdir()
    text = COURSE_FILE.read_text()
    changed = re.sub(r"(superellipse:\n(?:        .*\n)*?        points: )10", r"\g<1>7", text, count=1)
    assert changed != text
    course = tmp_path / "course" / "course.yaml"
    course.write_text(changed.replace("timeout_s: 60", "timeout_s: 45"))
    code, out, _ = run(capsys, "course", "sync-notebooks", "--source", tmp_path, "--check")
    assert code == 1 and out.splitlines() == [f"{tmp_path / 'notebooks' / n}: out of date with the course file"
                                              for n in sorted(p.name for p in (ROOT / "notebooks").glob("0[0-6]*"))]
    assert run(capsys, "course", "sync-notebooks", "--source", tmp_path)[0] == 0
    assert run(capsys, "course", "sync-notebooks", "--source", tmp_path, "--check")[:2] == (0, "")
    cells = nbformat.read(tmp_path / "notebooks" / NB03.name, as_version=4).cells
    superellipse = next(c.source for c in cells if c.source.startswith("## Exercise: the super-ellipse"))
    assert "- **7 points**, partial credit" in superellipse and "- **Limits**: 45 s and 2048 MB" in superellipse
    assert superellipse.count(BEGIN) == 1  # replaced, not appended again
    loop = next(c.source for c in nbformat.read(tmp_path / "notebooks" / "06_three_panda_simulation.ipynb",
                                                 as_version=4).cells if c.source.startswith("## Exercise: tune"))
    assert "- **Limits**: 300 s" in loop and "grading adds 6 checks" in loop  # its own timeout; its hidden box


def test_an_exercises_terms():
    course = load_course(COURSE_FILE)
    a = course.assignment("03_footprint_planner")
    terms = grading_terms(a, a.exercises[0])
    for said in ("**10 points**", "60 s and 2048 MB", "graded on its own", "imports too", "grading adds 10 checks",
                 "your own seed", "shown once the grades are published",
                 "`03_footprint_planner.ipynb`, to the assignment `03_footprint_planner`"):
        assert said in terms, said


def test_a_registered_question_needs_its_cells(tmp_path):
    notebook = nbformat.read(NB03, as_version=4)
    notebook.cells = [c for c in notebook.cells if f"{ANSWER_TAG}{QUESTION}" not in c.metadata.get("tags", [])]
    with pytest.raises(SyncError, match=f"{NB03.name}: written question '{QUESTION}' needs one markdown cell"):
        sync_notebook(notebook, NB03.name, load_course(COURSE_FILE))


@pytest.mark.parametrize("written, error", [
    ("      Bad-Id:\n        points: 3\n", "written.Bad-Id: a written question's id is lower case"),
    ("      q1:\n        points: -1\n", "written.q1.points: must be positive, got -1"),
    ("      q1:\n        marks: 3\n", "written.q1.marks: not a field (one of points)"),
])
def test_a_bad_written_question_is_one_line(tmp_path, written, error):
    (tmp_path / "course.yaml").write_text(
        "assignments:\n  hw1:\n    notebook: 03_footprint_planner.ipynb\n    exercises:\n      superellipse:\n"
        "        checker: mmtrack.course.exercises.superellipse:check_superellipse\n    written:\n" + written)
    with pytest.raises(CourseFileError, match=re.escape(f"course.yaml: assignments.hw1.{error}")):
        load_course(tmp_path / "course.yaml")


def student_notebook(path: Path, answer: str | None) -> Path:
    """Notebook 03 as a student hands it in: the answer cell filled in (None: the cell deleted)."""
    notebook = nbformat.read(NB03, as_version=4)
    cells = [c for c in notebook.cells if f"{ANSWER_TAG}{QUESTION}" in c.metadata.get("tags", [])]
    assert [c.source for c in cells] == [ANSWER_PLACEHOLDER]
    if answer is None:
        notebook.cells.remove(cells[0])
    else:
        cells[0].source = answer
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(notebook, path)
    return path


def test_written_answers_are_collected_per_student(tmp_path, capsys):
    answer = "$F_\\ell = 1$ is the boundary: it meets the axes at $c \\pm a$. $\\rho > 1$: <script>x</script>."
    ada = student_notebook(tmp_path / "in" / "ada.ipynb", answer)
    bob = student_notebook(tmp_path / "in" / "bob" / "03_footprint_planner.ipynb", ANSWER_PLACEHOLDER)  # a folder
    eve = student_notebook(tmp_path / "in" / "eve.ipynb", None)
    out = tmp_path / "written"
    code, stdout, err = run(capsys, "course", "collect-written", ada, bob.parent, eve, "--out", out,
                            "--course", COURSE_FILE, "--assignment", "03_footprint_planner")
    assert code == 1 and err == ""  # answers are missing
    assert stdout.splitlines()[:3] == ["ada: 1 of 1 answered", f"bob: 0 of 1 answered; missing: {QUESTION}",
                                       f"eve: 0 of 1 answered; missing: {QUESTION}"]
    assert sorted(p.name for p in out.iterdir()) == ["ada.html", "bob.html", "eve.html", "index.html"]
    page = (out / "ada.html").read_text()
    assert "Written question: the super-ellipse's level sets" in page and f"{QUESTION} (5 points)" in page
    assert r'it meets the axes at <span class="math">$c \pm a$</span>' in page  # rendered from markdown
    assert "&lt;script&gt;" in page and "<script>" not in page  # a student's HTML escaped
    assert BEGIN not in page and "No answer" not in page
    assert "src=" not in page and "<link" not in page  # self-contained: it loads nothing
    assert "No answer" in (out / "bob.html").read_text()
    assert "No answer" in (out / "eve.html").read_text()  # the answer cell deleted: missing too
    index = (out / "index.html").read_text()
    assert all(f'href="{s}.html"' in index for s in ("ada", "bob", "eve")) and "1 of 1" in index


def test_a_question_the_submission_lacks_is_missing(tmp_path, capsys):
    """Notebook 00 handed in to assignment 03: its written question is missing."""
    code, stdout, _ = run(capsys, "course", "collect-written", ROOT / "notebooks" / "00_world_and_team.ipynb",
                          "--out", tmp_path / "w", "--course", COURSE_FILE, "--assignment", "03_footprint_planner")
    assert code == 1 and stdout.startswith(f"00_world_and_team: 0 of 1 answered; missing: {QUESTION}")
    assert f"tagged <code>{QUESTION_TAG}{QUESTION}</code> is not in the submission" in (tmp_path / "w" /
                                                                            "00_world_and_team.html").read_text()


def test_all_answered_exits_0(tmp_path, capsys):
    ada = student_notebook(tmp_path / "ada.ipynb", "The boundary.")
    code, stdout, _ = run(capsys, "course", "collect-written", ada, "--out", tmp_path / "w")
    assert code == 0 and stdout.startswith("ada: 1 of 1 answered\n")


@pytest.mark.parametrize("args, error", [
    (["nope.ipynb"], "SUBMISSION: {tmp}/nope.ipynb: no such file or directory"),
    (["a.py"], "SUBMISSION: {tmp}/a.py: not a notebook (.ipynb)"),
    (["ada.ipynb", "x/ada.ipynb"], "SUBMISSION: two submissions are student 'ada'"),
    (["ada.ipynb", "--assignment", "hw9"], "--assignment: 'hw9' is not an assignment of"),
    (["ada.ipynb", "--out", "{tmp}"], "--out: {tmp} exists; use --force to overwrite it"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, error):
    student_notebook(tmp_path / "ada.ipynb", "An answer.")
    student_notebook(tmp_path / "x" / "ada.ipynb", "Another.")
    (tmp_path / "a.py").write_text("x = 1\n")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    paths = [str(tmp_path / a) if a.endswith((".ipynb", ".py")) else a for a in args]
    if "--out" not in paths:
        paths += ["--out", str(tmp_path / "w")]
    code, _, err = run(capsys, "course", "collect-written", *paths)
    assert code == 2 and err.startswith("mmtrack: error: " + error.replace("{tmp}", str(tmp_path)))
    assert err.count("\n") == 1 and not (tmp_path / "w").exists(), err
