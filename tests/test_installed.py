"""The built wheel works outside the checkout: installed into a new virtual environment in an empty
folder under a temporary directory, it checks and runs the shipped scenarios by name, writes the
examples and the notebooks, a copied-out notebook runs under nbval in short mode there, and an instructor's
course folder builds into hand-outs."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from mmtrack import __version__
from mmtrack.course.build import SOURCE_FILES

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _run(args: list, cwd: Path, env: dict | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    """`args` in `cwd`, with nothing of this checkout on the module path."""
    env = {k: v for k, v in (os.environ if env is None else env).items() if k != "PYTHONPATH"}
    return subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the new environment's bin folder, an empty working folder), mmtrack installed from its wheel."""
    root = tmp_path_factory.mktemp("installed")
    dist = root / "dist"
    # The sdist, then the wheel built from it (what an index serves): both pass twine's metadata check.
    built = _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", dist, ROOT], cwd=root)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    (wheel,) = dist.glob("mmtrack_drake-*.whl")
    (sdist,) = dist.glob("mmtrack_drake-*.tar.gz")
    twine = _run([sys.executable, "-m", "twine", "check", "--strict", wheel, sdist], cwd=root)
    assert twine.returncode == 0 and twine.stdout.count("PASSED") == 2, twine.stdout + twine.stderr
    venv = root / "venv"
    assert _run([sys.executable, "-m", "venv", venv], cwd=root).returncode == 0
    bin_dir = venv / "bin"
    # With the test tools alongside, at the versions of the project's lock for this Python when it has one.
    lock = ROOT / "requirements" / f"py{sys.version_info[0]}.{sys.version_info[1]}.txt"
    constraint = ["--constraint", lock] if lock.is_file() else []
    install = _run([bin_dir / "python", "-m", "pip", "install", "--quiet", *constraint, wheel, "nbval", "ipykernel",
                    "pytest"], cwd=root)
    assert install.returncode == 0, install.stdout[-2000:] + install.stderr[-2000:]
    work = root / "empty"
    work.mkdir()
    return bin_dir, work


def test_the_installed_package_is_not_the_checkout(installed):
    bin_dir, work = installed
    where = _run([bin_dir / "python", "-c", "import mmtrack; print(mmtrack.__file__)"], cwd=work)
    assert where.returncode == 0 and not Path(where.stdout.strip()).is_relative_to(ROOT), where.stdout


def test_check_and_run_shipped_scenarios_by_name(installed):
    bin_dir, work = installed
    check = _run([bin_dir / "mmtrack", "check", "paper"], cwd=work)
    assert check.returncode == 0 and check.stdout.strip().endswith("paper: OK"), check.stdout + check.stderr
    run = _run([bin_dir / "mmtrack", "run", "quick", "--until", "5", "--no-meshcat", "--quiet", "--out", "run"],
               cwd=work)
    assert run.returncode == 0, run.stdout + run.stderr  # a run, judged on its 5 s
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert summary["stl_verdict"] == "undecided"  # 5 s of the 20 s task decide nothing yet
    assert summary["sim_time_s"] == pytest.approx(5.0) and summary["min_obstacle_distance_m"] > 0
    assert summary["contacts"]["count"] == 0
    assert (work / "run" / "figures" / "object_position_error.png").is_file()


def test_examples_and_notebooks_are_written(installed):
    bin_dir, work = installed
    assert _run([bin_dir / "mmtrack", "examples", "--out", "examples"], cwd=work).returncode == 0
    assert {p.name for p in (work / "examples").glob("*.yaml")} >= {"paper.yaml", "quick.yaml"}
    copy = _run([bin_dir / "mmtrack", "check", "examples/quick.yaml"], cwd=work)
    assert copy.returncode == 0, copy.stderr
    assert _run([bin_dir / "mmtrack", "notebooks", "--out", "notebooks"], cwd=work).returncode == 0
    names = sorted(p.name for p in (work / "notebooks").glob("*.ipynb"))
    assert names == sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb")) and len(names) == 8


def test_a_copied_notebook_runs_there(installed):
    bin_dir, work = installed
    if not (work / "notebooks").is_dir():
        assert _run([bin_dir / "mmtrack", "notebooks", "--out", "notebooks"], cwd=work).returncode == 0
    env = {**os.environ, "MMTRACK_SHORT": "1", "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}
    nbval = _run([bin_dir / "python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "--nbval-lax",
                  "--nbval-current-env", "notebooks/01_stl_specification.ipynb"], cwd=work, env=env)
    assert nbval.returncode == 0, nbval.stdout[-3000:] + nbval.stderr[-2000:]
    assert " passed" in nbval.stdout.splitlines()[-1]


def test_an_instructor_builds_a_course_from_a_folder_of_their_own(installed):
    """`mmtrack course build --source` of the installed command on a course folder outside the checkout
    (the repository's notebooks, solutions, notes and source, as an instructor keeps them)."""
    bin_dir, work = installed
    folder = work / "my-course"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in (*SOURCE_FILES, "course", "docs"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, folder / name, ignore=ignore)
        else:
            folder.mkdir(exist_ok=True)
            shutil.copy2(src, folder / name)
    build = _run([bin_dir / "mmtrack", "course", "build", "--source", "my-course", "--out", "handouts", "--seed", "7"],
                 cwd=work)
    assert build.returncode == 0, build.stdout + build.stderr
    out = work / "handouts"
    students = sorted(p.name for p in (out / "student").glob("*.ipynb"))
    assert students == sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    bundle_03 = out / "autograder-03_footprint_planner.zip"  # one bundle per assignment of the course file
    assert bundle_03.stat().st_size > 0 and (out / "autograder" / "03_footprint_planner" / "seed").read_text() == "7\n"
    with zipfile.ZipFile(bundle_03) as bundle:
        assert {"setup.sh", "run_autograder", "course.yaml", "hidden/superellipse.py", "requirements/py3.11.txt",
                f"wheels/mmtrack_drake-{__version__}-py3-none-any.whl"} <= set(bundle.namelist())
    student_03 = (out / "student" / "03_footprint_planner.ipynb").read_text()
    assert "your code here" in student_03 and "BEGIN SOLUTION" not in student_03
