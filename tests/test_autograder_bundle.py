"""The Gradescope bundle as Gradescope runs it: unzipped into `autograder/source` of a temporary folder laid out
like Gradescope's image, its setup.sh makes a new venv (this Python, without apt) with exactly the versions of
the project's lock and the bundle's wheel, offline from the machine's package index (as tests/test_installed.py
installs), then run_autograder grades a solved notebook in `autograder/submission/` into
`autograder/results/results.json`, which must be valid Gradescope output."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from importlib import resources
from pathlib import Path

import jsonschema
import pytest

from mmtrack.course.grade import student_seed

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENT = "03_footprint_planner"
SEED, STUDENT = 11, "4242"
pytestmark = pytest.mark.slow


def _run(args: list, env: dict, timeout: float = 1800) -> subprocess.CompletedProcess:
    """`args` with nothing of this checkout on the module path (the bundle must carry what it needs)."""
    env = {k: v for k, v in {**os.environ, **env}.items() if k != "PYTHONPATH"}
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=env["AUTOGRADER"])


def _pins(text: str) -> dict[str, str]:
    """name -> version of the `name==version` lines (names normalised as pip does)."""
    return {re.sub(r"[-_.]+", "-", m[1]).lower(): m[2] for m in re.finditer(r"^([A-Za-z0-9_.-]+)==(\S+)", text, re.M)}


@pytest.fixture(scope="module")
def course(tmp_path_factory) -> Path:
    """`mmtrack course build --seed SEED` of this checkout."""
    out = tmp_path_factory.mktemp("build") / "course"
    build = subprocess.run([sys.executable, "-m", "mmtrack.app.cli", "course", "build", "--out", str(out), "--seed",
                            str(SEED)], cwd=ROOT, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    return out


def _layout(course: Path, assignment: str, root: Path) -> dict[str, str]:
    """Gradescope's layout in `root` for `assignment`'s bundle and its solved notebook; the environment
    that points setup.sh and run_autograder at it."""
    with zipfile.ZipFile(course / f"autograder-{assignment}.zip") as bundle:
        bundle.extractall(root / "source")
    for script in ("setup.sh", "run_autograder"):  # zip keeps no mode bits; Gradescope runs them with bash
        (root / "source" / script).chmod(0o755)
    (root / "submission").mkdir()
    (root / "submission" / f"{assignment}.ipynb").write_bytes(
        (course / "instructor" / "notebooks" / f"{assignment}.ipynb").read_bytes())
    (root / "results").mkdir()
    (root / "submission_metadata.json").write_text(json.dumps({"users": [{"id": STUDENT, "name": "Ada"}]}))
    return {"AUTOGRADER": str(root), "AUTOGRADER_APT": "0", "AUTOGRADER_PYTHON": sys._base_executable}


@pytest.fixture(scope="module")
def graded(course, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """(the autograder root, run_autograder's run) after setup.sh, for 03's bundle on its solved notebook."""
    root = tmp_path_factory.mktemp("gradescope") / "autograder"
    env = _layout(course, ASSIGNMENT, root)
    setup = _run(["bash", root / "source" / "setup.sh"], env)
    assert setup.returncode == 0, setup.stdout[-3000:] + setup.stderr[-3000:]
    return root, _run(["bash", root / "source" / "run_autograder"], env, timeout=600)


def _results(root: Path) -> dict:
    """results.json of `root`, validated against Gradescope's schema."""
    results = json.loads((root / "results" / "results.json").read_text())
    schema = json.loads((resources.files("mmtrack.course") / "gradescope_results.schema.json").read_text())
    jsonschema.validate(results, schema)
    return results


def test_setup_installs_exactly_the_lock_and_the_wheel(graded):
    root, _ = graded
    lock = _pins((ROOT / "requirements" / f"py{sys.version_info[0]}.{sys.version_info[1]}.txt").read_text())
    freeze = subprocess.run([root / "venv" / "bin" / "python", "-m", "pip", "list", "--format", "freeze"],
                            capture_output=True, text=True, check=True).stdout
    installed = _pins(freeze)
    assert installed.pop("mmtrack-drake") == __import__("mmtrack").__version__
    for tool in ("pip", "setuptools", "wheel"):  # what the venv comes with, unless the lock pins it
        if tool not in lock:
            installed.pop(tool, None)
    assert installed == lock  # every package of the lock at its version, and nothing else
    where = subprocess.run([root / "venv" / "bin" / "python", "-c", "import mmtrack; print(mmtrack.__file__)"],
                           capture_output=True, text=True, cwd=root, env={"PATH": os.environ["PATH"]})
    assert Path(where.stdout.strip()).is_relative_to(root / "venv"), where.stdout + where.stderr


def test_run_autograder_writes_valid_results(graded):
    root, run = graded
    assert run.returncode == 0, run.stderr[-3000:]
    results = _results(root)
    tests = results["tests"]
    assert [t["name"] for t in tests] == [
        "03 superellipse: super-ellipse F_l(b)", "03 superellipse: super-ellipse F_l(b), hidden checks",
        "03 add_centroid_constraint: the centroid constraint (12b) in a MathematicalProgram",
        "03 add_centroid_constraint: the centroid constraint (12b) in a MathematicalProgram, hidden checks"]
    for test in tests:
        assert test["score"] == pytest.approx(test["max_score"]) and test["max_score"] > 0
        assert test["status"] == "passed" and "PASSED" in test["output"]
        assert test.get("visibility") == ("after_published" if test["name"].endswith("hidden checks") else None)
    assert results["score"] == pytest.approx(20) == pytest.approx(sum(t["max_score"] for t in tests))
    assert f"Seed of your checks: {student_seed(SEED, STUDENT)}." in results["output"]


def test_the_physics_exercise_grades_in_the_installed_venv(course, graded, tmp_path):
    """06's bundle (the same wheel and locks, so the image setup.sh builds is the same: its venv reused) on
    06's solved notebook: held_target and loop_tuning, whose closed loops run on the student's box and the
    hidden heavier one, full marks."""
    installed, _ = graded
    root = tmp_path / "autograder"
    env = _layout(course, "06_three_panda_simulation", root)
    for name in ("wheels", "requirements"):
        assert sorted((p.name, p.read_bytes()) for p in (root / "source" / name).iterdir()) == sorted(
            (p.name, p.read_bytes()) for p in (installed / "source" / name).iterdir())
    (root / "venv").symlink_to(installed / "venv")
    run = _run(["bash", root / "source" / "run_autograder"], env, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    results = _results(root)
    names = [t["name"] for t in results["tests"]]
    assert [n.split(":")[0] for n in names] == ["06 held_target"] * 2 + ["06 loop_tuning"] * 2, names
    assert all(t["status"] == "passed" for t in results["tests"]), results["tests"]
    assert results["score"] == pytest.approx(20)
    assert results["tests"][3]["visibility"] == "after_published" and "6 checks" in results["tests"][3]["output"]
