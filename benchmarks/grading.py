"""Grading throughput: generated submissions of notebooks 03 and 06 graded by `mmtrack grade` with 1 and 2
jobs: wall time, seconds a student, peak memory (not a test; prints a table).

    .venv/bin/python benchmarks/grading.py                                  # 60 submissions of 03 and of 06
    .venv/bin/python benchmarks/grading.py --notebooks 06 --submissions 9  # each combination of answers once
    .venv/bin/python benchmarks/grading.py --quick --notebooks 03           # 4 submissions: a smoke test

Each submission is a student's folder with the assignment's notebook, its cells tagged `exercise` made from
course/solutions: each exercise correct, partly wrong or not implemented (`strip_solution`, what students
are handed), one in three each, in every combination over 9 students (06's `loop_tuning`: not implemented,
the detuned defaults, which run the closed loop and fail, or the solution). They are graded as Gradescope's
`run_autograder` grades them: `--assignment NAME --hidden course/hidden --seed S`, so hidden checks and
per-student variants included. The JSON of 1 and of 2 jobs must be the same (the seconds aside). Peak
memory: the resident set of the grader and its workers together, and of the largest worker, sampled every
0.1 s with psutil; fewer submissions than 60 are extrapolated to 60 linearly (printed as such).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import nbformat
import psutil

from mmtrack.course.build import solution_path, strip_solution
from mmtrack.course.course_file import Exercise, default_course

ROOT = Path(__file__).resolve().parent.parent
HIDDEN = ROOT / "course" / "hidden"
KINDS = ("not implemented", "partly wrong", "correct")
# A wrong answer per exercise: (text of the solution, its replacement), or a whole function of its own.
WRONG = {
    "superellipse": ("** 4", "** 2"),
    "add_centroid_constraint": ("<= eps**2", "<= eps"),
    "held_target": ('side="right"', 'side="left"'),
    "loop_tuning": 'def loop_tuning(object_mass_kg):\n    return {}  # the detuned defaults\n',
}
SEED = 2026


def _answer(ex: Exercise, kind: str) -> str:
    solution = solution_path(ROOT, ex).read_text()
    if kind == "correct":
        return solution
    if kind == "not implemented":
        return strip_solution(solution)
    wrong = WRONG[ex.function]
    if isinstance(wrong, str):
        return wrong
    if wrong[0] not in solution:
        raise SystemExit(f"{solution_path(ROOT, ex)} no longer has {wrong[0]!r}: update WRONG")
    return solution.replace(*wrong)


def write_submissions(out: Path, assignment_name: str, n: int) -> list[Path]:
    """n students' folders, student i's exercise j of kind KINDS[(i // 3**j) % 3]."""
    assignment = default_course().assignment(assignment_name)
    folders = []
    for i in range(n):
        nb = nbformat.v4.new_notebook()
        nb.cells = [nbformat.v4.new_code_cell(_answer(ex, KINDS[(i // 3**j) % 3]),
                                              metadata={"tags": ["exercise"]})
                    for j, ex in enumerate(assignment.exercises)]
        folder = out / f"s{i:02d}"
        folder.mkdir(parents=True)
        nbformat.write(nb, folder / assignment.notebook)
        folders.append(folder)
    return folders


@dataclass(frozen=True)
class Run:
    wall_s: float
    slowest_student_s: float
    peak_total_mb: float  # the grader and its workers at once
    peak_worker_mb: float
    report: dict


def _sample(grader: psutil.Process, done: threading.Event, peaks: list[float]) -> None:
    """Until `done`: the largest total and single-worker resident set (MB) of the grader's process tree."""
    while not done.wait(0.1):
        try:
            workers = [p.memory_info().rss for p in grader.children(recursive=True)]
            total = grader.memory_info().rss + sum(workers)
        except psutil.NoSuchProcess:  # a worker ended between listing and reading
            continue
        peaks[0], peaks[1] = max(peaks[0], total / 2**20), max(peaks[1], max(workers, default=0) / 2**20)


def grade(folders: list[Path], assignment: str, jobs: int) -> Run:
    """`mmtrack grade` of the folders under `assignment` with `jobs` jobs, timed and sampled."""
    command = [sys.executable, "-m", "mmtrack.app.cli", "grade", *map(str, folders), "--assignment", assignment,
               "--hidden", str(HIDDEN), "--seed", str(SEED), "--format", "json", "--jobs", str(jobs)]
    peaks = [0.0, 0.0]
    done = threading.Event()
    start = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out:
        grader = subprocess.Popen(command, stdout=out, stderr=subprocess.PIPE, text=True)
        sampler = threading.Thread(target=_sample, args=(psutil.Process(grader.pid), done, peaks))
        sampler.start()
        err = grader.communicate()[1]
        wall = time.perf_counter() - start
        done.set()
        sampler.join()
        if grader.returncode not in (0, 1):
            raise SystemExit(f"mmtrack grade exited {grader.returncode}: {err}")
        out.seek(0)
        report = json.load(out)
    slowest = max(s.pop("seconds") for s in report["students"])
    return Run(wall, slowest, peaks[0], peaks[1], report)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--submissions", type=int, default=60, help="students per notebook (default 60)")
    ap.add_argument("--notebooks", nargs="+", default=["03", "06"], choices=("03", "06"), help="default: 03 06")
    ap.add_argument("--quick", action="store_true", help="4 submissions: a smoke test")
    args = ap.parse_args()
    n = 4 if args.quick else args.submissions
    names = {a.notebook[:2]: a.name for a in default_course().assignments}
    print(f"mmtrack grade of {n} generated submissions per notebook ({os.cpu_count()} cores, "
          f"{psutil.virtual_memory().total / 2**30:.0f} GB)")
    print(f"{'assignment':<26} {'jobs':>4} {'wall s':>7} {'s/student':>9} {'slowest s':>9} {'60 students':>15} "
          f"{'peak MB':>7} {'worker MB':>9} {'mean score':>10}")
    for notebook in args.notebooks:
        name = names[notebook]
        with tempfile.TemporaryDirectory(prefix="mmtrack-grading-") as tmp:
            folders = write_submissions(Path(tmp), name, n)
            runs = {jobs: grade(folders, name, jobs) for jobs in (1, 2)}
        if runs[1].report != runs[2].report:
            raise SystemExit(f"{name}: 2 jobs graded otherwise than 1")
        scores = [s["score"] for s in runs[1].report["students"]]
        for jobs, r in runs.items():
            sixty = f"{60 * r.wall_s / n / 60:.1f} min" + ("" if n == 60 else " (ext.)")
            print(f"{name:<26} {jobs:>4} {r.wall_s:>7.1f} {r.wall_s / n:>9.2f} {r.slowest_student_s:>9.1f} "
                  f"{sixty:>15} {r.peak_total_mb:>7.0f} {r.peak_worker_mb:>9.0f} {sum(scores) / n:>10.2f}")


if __name__ == "__main__":
    main()
