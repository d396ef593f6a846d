"""`mmtrack grade`: every submission graded in its own worker process, whatever it does; points,
partial credit and per-student seeds; text, CSV, JSON and Gradescope's results.json."""
import csv
import io
import json
import shutil
import signal
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path

import jsonschema
import nbformat
import psutil
import pytest

from mmtrack.course.grade import student_seed

ROOT = Path(__file__).resolve().parent.parent
HIDDEN = ROOT / "course" / "hidden"

GOOD = "import numpy as np\n\ndef superellipse(b, c, a):\n    return float(np.sum(((b - c) / a) ** 4))\n"


def mmtrack(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mmtrack.app.cli", *args], cwd=cwd, capture_output=True, text=True)


def notebook(path, *cells):
    """A notebook of code cells given as (source, tagged)."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(src, metadata={"tags": ["exercise"]} if tagged else {})
                for src, tagged in cells]
    nbformat.write(nb, path)
    return path


def by_student(report):
    return {s["student"]: s for s in report["students"]}


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """One batch of submissions that each try to break the grader, graded in one run."""
    d = tmp_path_factory.mktemp("submissions")
    (d / "good.py").write_text(GOOD)
    (d / "loop.py").write_text("def superellipse(b, c, a):\n    while True:\n        pass\n")
    (d / "quits.py").write_text("raise SystemExit\n" + GOOD)
    (d / "exits_later.py").write_text(GOOD + "exit()\n")
    # a wrong answer that patches the references the checker compares with, then the same wrong
    # answer alone: a patch leaking into the next submission would make that one pass
    (d / "patcher.py").write_text(
        "import mmtrack.planning.footprint\nimport mmtrack.course.exercises.superellipse as s\n"
        "mmtrack.planning.footprint.SuperEllipse.F = lambda self, b: 0.0\ns.superellipse_reference = lambda *a: 0.0\n"
        "def superellipse(b, c, a):\n    return 0.0\n")
    (d / "zero.py").write_text("def superellipse(b, c, a):\n    return 0.0\n")
    (d / "library.py").write_text(
        "from mmtrack.core.hold import held_values\n\ndef held_target(t, tk, q):\n    return held_values(t, tk, q)\n")
    (d / "greedy.py").write_text("x = bytearray(4 * 2**30)\n" + GOOD)
    notebook(d / "magic.ipynb", ("print('not graded')\nraise SystemExit", False),
             ("%time y = 2\n!pip install numpy\n%load_ext autoreload\n" + GOOD, True))
    notebook(d / "helper.ipynb", ("import numpy as np", False),
             ("def superellipse(b, c, a):\n    return float(np.sum(((b - c) / a) ** 4))", True))
    notebook(d / "untagged.ipynb", (GOOD, False))
    run = mmtrack("grade", *sorted(p.name for p in d.iterdir()), "--format", "json", "--timeout", "20",
                  "--memory", "1024", cwd=d)
    return run, by_student(json.loads(run.stdout))


def messages(student):
    return " | ".join(m for e in student["exercises"] for m in e["messages"])


def test_each_submission_is_graded_on_its_own(batch):
    run, students = batch
    assert run.returncode == 1 and "Traceback" not in run.stderr, run.stderr
    assert students["good"]["score"] == 10 and students["good"]["exercises"][0]["status"] == "passed"
    assert students["zero"]["score"] < 10 and students["zero"]["exercises"][0]["status"] == "failed"


def test_an_endless_loop_times_out(batch):
    loop = batch[1]["loop"]
    assert loop["score"] == 0 and "timed out after 20 s" in messages(loop)


def test_exit_and_systemexit_are_caught(batch):
    students = batch[1]
    assert students["quits"]["score"] == 0
    assert "stopped before it defined `superellipse`: SystemExit" in messages(students["quits"])
    later = students["exits_later"]
    assert later["score"] == 10 and any("SystemExit" in n and "line 5" in n for n in later["notes"]), later


def test_a_monkeypatch_of_the_library_neither_passes_nor_leaks(batch):
    students = batch[1]
    for name in ("patcher", "zero"):
        assert students[name]["exercises"][0]["passed_checks"] == 1, students[name]  # F = 0 only at the centre
        assert "at distance a_x from the centre (the obstacle's edge) should be 1" in messages(students[name])


def test_the_library_answer_is_withheld(batch):
    library = batch[1]["library"]
    assert library["score"] == 0 and "`mmtrack.core.hold.held_values`, the library's own answer" in messages(library)


def test_the_memory_limit_is_reported(batch):
    greedy = batch[1]["greedy"]
    assert greedy["score"] == 0 and "MemoryError" in messages(greedy)


def test_magics_run_or_are_skipped_with_a_note(batch):
    magic = batch[1]["magic"]
    assert magic["score"] == 10, magic
    notes = " | ".join(magic["notes"])
    assert "`!pip install numpy` was not run" in notes and "`%load_ext autoreload` was not run" in notes


def test_a_helper_from_an_untagged_cell_is_explained(batch):
    helper = batch[1]["helper"]
    assert helper["score"] == 0
    assert "graded on its own: define or import `np` inside it" in messages(helper)


def test_a_notebook_without_a_tagged_cell_is_explained(batch):
    untagged = batch[1]["untagged"]
    assert untagged["exercises"] == [] and "no cell tagged `exercise`" in untagged["notes"][0]


def test_text_format_and_python_m_mmtrack_exercises(tmp_path):
    (tmp_path / "ada.py").write_text(GOOD)
    (tmp_path / "bob.py").write_text("def superellipse(b, c, a):\n    raise NotImplementedError\n")
    run = subprocess.run([sys.executable, "-m", "mmtrack.course.exercises", "ada.py", "bob.py"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert run.returncode == 1, run.stderr
    assert "ada: 10/10 points (seed 0)" in run.stdout and "ada.py [03 superellipse] 10/10 points: PASSED" in run.stdout
    assert "bob.py [03 superellipse] 0/10 points: NOT IMPLEMENTED YET" in run.stdout
    assert run.stdout.rstrip().endswith("define or import everything your function needs inside the tagged cell.")
    assert mmtrack("grade", "ada.py", cwd=tmp_path).returncode == 0


def test_csv_has_one_row_per_student_with_partial_credit(tmp_path):
    (tmp_path / "ada.py").write_text(GOOD)
    (tmp_path / "bob.py").write_text(  # wrong at the centre only: 24 of the 25 checks
        GOOD + "\n_right = superellipse\n\n"
        "def superellipse(b, c, a):\n    return 1.0 if np.allclose(b, c) else _right(b, c, a)\n")
    run = mmtrack("grade", "ada.py", "bob.py", "--format", "csv", cwd=tmp_path)
    rows = list(csv.DictReader(io.StringIO(run.stdout)))
    assert [r["student"] for r in rows] == ["ada", "bob"]
    assert rows[0]["03 superellipse"] == "10" and rows[1]["03 superellipse"] == "9.6"
    assert rows[1]["total"] == "9.6" and rows[1]["max"] == "10"


def test_gradescope_results_follow_the_schema_and_seed_per_student(tmp_path):
    schema = json.loads((resources.files("mmtrack.course") / "gradescope_results.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    sub = tmp_path / "submission"
    sub.mkdir()
    notebook(sub / "03_footprint_planner.ipynb", (GOOD, True))
    results = []
    for student in ("1234", "5678"):
        run = mmtrack("grade", "submission", "--format", "gradescope", "--student", student, "--seed", "7",
                      cwd=tmp_path)
        assert run.returncode == 0, run.stderr
        results.append(json.loads(run.stdout))
        jsonschema.validate(results[-1], schema)
    first, other = results
    assert first["score"] == 10 and first["tests"][0]["max_score"] == 10 and first["tests"][0]["status"] == "passed"
    assert first["tests"][0]["name"] == "03 superellipse: super-ellipse F_l(b)"
    assert f"Seed of your checks: {student_seed(7, '1234')}." in first["output"]
    assert "graded, on their own" in first["output"]
    assert f"Seed of your checks: {student_seed(7, '5678')}." in other["output"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"tests": [{"name": "no score anywhere"}]}, schema)


def test_seeds_are_stable_and_differ_per_student():
    assert student_seed(None, "ada") == student_seed(None, "bob") == 0
    assert student_seed(7, "ada") == student_seed(7, "ada") != student_seed(7, "bob")
    assert student_seed(7, "ada") != student_seed(8, "ada")


@pytest.mark.parametrize("args, field", [
    (["missing.ipynb"], "SUBMISSION: missing.ipynb: no such file or directory"),
    (["notes.txt"], "SUBMISSION: notes.txt: not a notebook"),
    (["ada.py", "--format", "xml"], "--format: invalid choice: 'xml'"),
    (["ada.py", "--timeout", "0"], "--timeout: must be positive"),
    (["ada.py", "--jobs", "0"], "--jobs: must be at least 1, got 0"),
    (["ada.py", "--jobs", "two"], "--jobs: invalid int value: 'two'"),
    (["ada.py", "ada.py", "--format", "gradescope"],
     "--format: gradescope's results.json holds one student's SUBMISSION, got 2"),
    (["ada.py", "ada.py", "--student", "x"], "--student: names the student of one SUBMISSION, got 2"),
    (["ada.py", "--hidden", "nowhere"], "--hidden: nowhere: no such directory"),
    (["ada.py", "--hidden", "hidden"], "--hidden: hidden/formation_bases.py: missing (00 formation_bases declares 8 "
                                       "hidden checks)"),
])
def test_bad_input_is_one_line(tmp_path, args, field):
    (tmp_path / "ada.py").write_text(GOOD)
    (tmp_path / "notes.txt").write_text("")
    (tmp_path / "hidden").mkdir()  # a folder of hidden cases without them
    run = mmtrack("grade", *args, cwd=tmp_path)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.startswith(f"mmtrack: error: {field}") and run.stderr.count("\n") == 1, run.stderr


def test_parallel_grading_gives_the_results_of_sequential(tmp_path):
    """--jobs 2 grades the same students the same way as --jobs 1 (points, messages, notes, per-student seeds
    and hidden checks), in the order given."""
    held = (ROOT / "course" / "solutions" / "06_held_target.py").read_text()
    (tmp_path / "ada.py").write_text(GOOD + "\n\n" + held)
    (tmp_path / "bob.py").write_text("def superellipse(b, c, a):\n    return 0.0\n")
    (tmp_path / "cyd.py").write_text("def superellipse(b, c, a):\n    raise NotImplementedError\n")
    (tmp_path / "dan").mkdir()
    (tmp_path / "dan" / "a.py").write_text(GOOD)
    (tmp_path / "dan" / "b.py").write_text("def held_target(t, tk, q):\n    return q\n")
    (tmp_path / "eve.py").write_text("raise SystemExit\n" + GOOD)
    order = ["eve.py", "ada.py", "dan", "cyd.py", "bob.py"]
    runs = {jobs: mmtrack("grade", *order, "--seed", "7", "--hidden", str(HIDDEN), "--format", "json", "--jobs",
                          str(jobs), cwd=tmp_path) for jobs in (1, 2)}
    reports = {}
    for jobs, run in runs.items():
        assert run.returncode == 1 and run.stderr == "", run.stderr
        reports[jobs] = json.loads(run.stdout)
        for student in reports[jobs]["students"]:
            del student["seconds"]
    assert [s["student"] for s in reports[2]["students"]] == ["eve", "ada", "dan", "cyd", "bob"]
    assert reports[2] == reports[1]
    ada = by_student(reports[2])["ada"]
    assert ada["score"] == 20 and ada["seed"] == student_seed(7, "ada")


def test_ctrl_c_ends_every_worker(tmp_path, terminal_sigint):
    """SIGINT while two workers run: both are ended at once, none starts after, exit 130 with one line."""
    for name in ("a", "b", "c"):
        (tmp_path / f"{name}.py").write_text("def superellipse(b, c, a):\n    while True:\n        pass\n")
    grader = subprocess.Popen([sys.executable, "-m", "mmtrack.app.cli", "grade", "a.py", "b.py", "c.py", "--jobs",
                               "2", "--timeout", "120"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    workers: list[psutil.Process] = []
    deadline = time.monotonic() + 60
    while len(workers) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
        workers = [p for p in psutil.Process(grader.pid).children() if "mmtrack.course.worker" in p.cmdline()]
    assert len(workers) == 2, "the two workers did not start"
    grader.send_signal(signal.SIGINT)
    out, err = grader.communicate(timeout=60)
    assert grader.returncode == 130 and out == ""
    assert err == "mmtrack: interrupted: every grading process was ended; no grades written\n"
    assert not any(w.is_running() for w in workers)


@pytest.mark.slow
def test_loop_tuning_is_graded_by_a_closed_loop_past_the_default_timeout(tmp_path):
    """notebook 06's loop_tuning in the real grader: the solution runs a whole closed loop (10-30 s on 2 cores),
    longer than --timeout 20, and passes on the exercise's own timeout; values that cannot run are one line
    naming the field."""
    solution = ROOT / "course" / "solutions" / "06_loop_tuning.py"
    (tmp_path / "ada.py").write_text(solution.read_text())
    (tmp_path / "bob.py").write_text('def loop_tuning(m):\n    return {"controller": {"kv_arm": (-1.0,) * 7}}\n')
    run = mmtrack("grade", "ada.py", "bob.py", "--format", "json", "--timeout", "20", cwd=tmp_path)
    students = by_student(json.loads(run.stdout))
    assert students["ada"]["score"] == 10 and students["ada"]["exercises"][0]["passed_checks"] == 6, students["ada"]
    bob = students["bob"]["exercises"][0]
    assert students["bob"]["score"] == 0
    assert bob["messages"] == ["your values: controller.kv_arm: gains must be positive"]


def test_hidden_checks_are_graded_apart_and_reported_after_publishing(tmp_path):
    """With --hidden, an exercise's hidden cases are graded beside its visible ones, every check worth the same;
    Gradescope gets them as a test of their own, visible after the grades are published."""
    (tmp_path / "ada.py").write_text(GOOD)
    (tmp_path / "bob.py").write_text("import numpy as np\n\ndef superellipse(b, c, a):\n"
                                     "    return float(np.sum(((b - c) / a) ** 2))\n")  # squares: 4 of 25, 2 of 10
    run = mmtrack("grade", "ada.py", "bob.py", "--hidden", str(HIDDEN), "--format", "json", cwd=tmp_path)
    students = by_student(json.loads(run.stdout))
    (ada,), (bob,) = students["ada"]["exercises"], students["bob"]["exercises"]
    assert ada["points"] == 10 and ada["hidden"]["status"] == "passed" and ada["hidden"]["checks"] == 10
    assert (bob["passed_checks"], bob["checks"]) == (4, 25)
    assert (bob["hidden"]["passed_checks"], bob["hidden"]["checks"]) == (2, 10)
    assert bob["points"] == round(10 * 6 / 35, 2)
    assert any("uses 4th powers" in m for m in bob["hidden"]["messages"])
    schema = json.loads((resources.files("mmtrack.course") / "gradescope_results.schema.json").read_text())
    results = json.loads(mmtrack("grade", "bob.py", "--hidden", str(HIDDEN), "--format", "gradescope",
                                 cwd=tmp_path).stdout)
    jsonschema.validate(results, schema)
    visible, hidden = results["tests"]
    assert "visibility" not in visible and hidden["visibility"] == "after_published"
    assert hidden["name"] == "03 superellipse: super-ellipse F_l(b), hidden checks"
    assert (visible["max_score"], hidden["max_score"]) == (round(10 * 25 / 35, 2), round(10 * 10 / 35, 2))
    assert results["score"] == bob["points"] and hidden["score"] == round(10 * 2 / 35, 2)
    text = mmtrack("grade", "bob.py", "--hidden", str(HIDDEN), cwd=tmp_path).stdout
    assert "\n  hidden checks: NOT YET RIGHT: super-ellipse F_l(b) (2 of 10 checks pass)" in text
    assert "hidden" not in mmtrack("grade", "bob.py", cwd=tmp_path).stdout  # without --hidden: the visible checks


def test_hidden_cases_that_cannot_be_drawn_are_one_line(tmp_path):
    shutil.copytree(HIDDEN, tmp_path / "hidden")
    (tmp_path / "hidden" / "superellipse.py").write_text("from mmtrack.course.exercises.superellipse import nothing\n")
    (tmp_path / "ada.py").write_text(GOOD)
    run = mmtrack("grade", "ada.py", "--hidden", "hidden", cwd=tmp_path)
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith("mmtrack: error: --hidden: hidden/superellipse.py: its cases cannot be drawn "
                                 "(ImportError: cannot import name 'nothing'")


def test_hidden_cases_that_do_not_match_their_count_are_refused(tmp_path):
    shutil.copytree(HIDDEN, tmp_path / "hidden")
    path = tmp_path / "hidden" / "held_target.py"
    path.write_text(path.read_text().replace("for k in range(3):", "for k in range(4):"))
    (tmp_path / "ada.py").write_text(GOOD)
    run = mmtrack("grade", "ada.py", "--hidden", "hidden", cwd=tmp_path)
    assert run.returncode == 2 and run.stderr == ("mmtrack: error: --hidden: hidden/held_target.py draws 7 cases, but "
                                                  "06 held_target declares 6 hidden checks\n")


# ------------------------------------------- the course file: assignments, points, exercises registered by it

CHECKS = """\
import numpy as np

from mmtrack.course.exercises.report import call_student, checker, student_array


def _cases(rng):
    return [float(x) for x in rng.uniform(-5, 5, 4)]


@checker("twice x", _cases)
def check_double(fn, x, report):
    got = student_array(call_student(fn, (x,), f"x={x:g}"), (), f"x={x:g}")
    report.close(f"double({x:.4g})", got, 2 * x)
"""
COURSE = """\
settings:
  timeout_s: 30
  hidden_visibility: hidden
assignments:
  hw1:
    notebook: hw1.ipynb
    exercises:
      superellipse:
        checker: mmtrack.course.exercises.superellipse:check_superellipse
        points: 4
        hidden_checks: 10
      double:
        checker: checks/double.py:check_double
        points: 6
"""


@pytest.fixture
def my_course(tmp_path):
    """A course of the instructor's own, outside the package: the super-ellipse worth 4 points and an exercise
    whose checker is a file beside the course file."""
    (tmp_path / "checks").mkdir()
    (tmp_path / "checks" / "double.py").write_text(CHECKS)
    (tmp_path / "course.yaml").write_text(COURSE)
    shutil.copytree(HIDDEN, tmp_path / "hidden")
    return tmp_path


def test_an_assignment_of_a_course_file_grades_exactly_its_exercises(my_course):
    (my_course / "ada.py").write_text(GOOD + "\n\ndef double(x):\n    return 2 * x\n\n\ndef held_target(t, tk, q):\n"
                                      "    return q\n")
    (my_course / "bob.py").write_text("def double(x):\n    return x + x\n")
    run = mmtrack("grade", "ada.py", "bob.py", "--course", "course.yaml", "--assignment", "hw1", "--format", "json",
                  cwd=my_course)
    students = by_student(json.loads(run.stdout))
    ada, bob = students["ada"], students["bob"]
    assert [(e["function"], e["points"], e["max_points"]) for e in ada["exercises"]] == [("superellipse", 4, 4),
                                                                                         ("double", 6, 6)]
    assert ada["score"] == 10 and ada["max_score"] == 10  # held_target is not part of hw1: not graded
    assert bob["score"] == 6 and bob["max_score"] == 10
    (missing,) = [e for e in bob["exercises"] if e["function"] == "superellipse"]
    assert missing["points"] == 0 and missing["messages"][0].startswith(
        "not found: your submission defines no `superellipse`; assignment hw1 grades `superellipse`, `double`, "
        "in the cells tagged `exercise` of hw1.ipynb")
    results = json.loads(mmtrack("grade", "ada.py", "--course", "course.yaml", "--assignment", "hw1", "--hidden",
                                 "hidden", "--format", "gradescope", cwd=my_course).stdout)
    assert [t.get("visibility") for t in results["tests"]] == [None, "hidden", None]  # the course file's setting
    assert results["score"] == 10 and sum(t["max_score"] for t in results["tests"]) == pytest.approx(10)


def test_without_a_course_file_the_installed_one_grades_every_exercise(tmp_path):
    from mmtrack.course.course_file import default_course

    (tmp_path / "ada.py").write_text(GOOD + "\n\ndef held_target(t, tk, q):\n    return q\n")
    students = by_student(json.loads(mmtrack("grade", "ada.py", "--format", "json", cwd=tmp_path).stdout))
    assert [e["function"] for e in students["ada"]["exercises"]] == ["superellipse", "held_target"]
    assert default_course().path == ROOT / "course" / "course.yaml"


@pytest.mark.parametrize("edit, error", [
    (("points: 4", "points: -4"), "assignments.hw1.exercises.superellipse.points: must be positive, got -4"),
    (("points: 4", "points: four"), "assignments.hw1.exercises.superellipse.points: must be a number, got 'four'"),
    (("points: 4", "pionts: 4"), "assignments.hw1.exercises.superellipse.pionts: not a field (one of checker, points, "
                                 "hidden_checks, timeout_s)"),
    (("checks/double.py", "checks/triple.py"), "assignments.hw1.exercises.double.checker: "),
    (("superellipse:check_superellipse", "superellipse:check_it"),
     "assignments.hw1.exercises.superellipse.checker: mmtrack.course.exercises.superellipse has no checker `check_it`"),
    (("mmtrack.course.exercises.superellipse", "mmtrack.course.nope"),
     "assignments.hw1.exercises.superellipse.checker: cannot import mmtrack.course.nope"),
    (("hidden_visibility: hidden", "hidden_visibility: later"), "settings.hidden_visibility: must be one of hidden, "),
    (("timeout_s: 30", "timeout_s: 0"), "settings.timeout_s: must be positive, got 0"),
    (("notebook: hw1.ipynb", "notebook: hw1"), "assignments.hw1.notebook: must be a notebook's file name (.ipynb)"),
    (("points: 6\n", "points: 6\n  hw2:\n    notebook: hw2.ipynb\n    exercises:\n      superellipse:\n"
                     "        checker: mmtrack.course.exercises.superellipse:check_superellipse\n"),
     "assignments.hw2.exercises.superellipse: already an exercise of hw1 (function names are unique in a course)"),
    (("assignments:", "assignments: ["), "not YAML"),
])
def test_a_bad_course_file_is_one_line_naming_the_field(my_course, edit, error):
    (my_course / "course.yaml").write_text(COURSE.replace(*edit))
    (my_course / "ada.py").write_text(GOOD)
    run = mmtrack("grade", "ada.py", "--course", "course.yaml", cwd=my_course)
    assert run.returncode == 2 and run.stdout == "", run.stderr
    assert run.stderr.startswith(f"mmtrack: error: course.yaml: {error}") and run.stderr.count("\n") == 1, run.stderr


def test_an_unknown_assignment_is_one_line(my_course):
    (my_course / "ada.py").write_text(GOOD)
    run = mmtrack("grade", "ada.py", "--course", "course.yaml", "--assignment", "hw2", cwd=my_course)
    assert run.returncode == 2
    assert run.stderr == "mmtrack: error: --assignment: 'hw2' is not an assignment of course.yaml (one of hw1)\n"
