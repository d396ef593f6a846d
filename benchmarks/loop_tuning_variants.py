"""notebook 06's `loop_tuning` on per-student variants: for each student's seed, the box drawn, what
quick.yaml's own values (`default_values`, undoing the detuning) score on it, what the reference solution
(course/solutions/06_loop_tuning.py) scores on it and on the hidden heavier box, and the seconds of a grade
(not a test; prints a table).

    .venv/bin/python benchmarks/loop_tuning_variants.py                # 20 students
    .venv/bin/python benchmarks/loop_tuning_variants.py --students 3   # a smoke test

Seeds are the grader's per-student seeds (`mmtrack grade --seed 2026`, students s00, s01, ...). Each grade
is the checker's in this process (`check_loop_tuning(fn, seed=...)`, then the hidden cases judged like the
worker judges them): one closed loop each for the defaults and the reference, one more for the hidden box.
"grade s" is the reference's visible plus hidden, what a worker spends beside its start-up, against the
exercise's `timeout_s` in the course file. Exit status 1 if the defaults pass or the reference fails on
any seed.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from mmtrack.course.exercises.answers import withheld
from mmtrack.course.exercises.loop_tuning import check_loop_tuning, default_values, draw_mass
from mmtrack.course.exercises.registry import exercise as find_exercise
from mmtrack.course.grade import student_seed
from mmtrack.course.hidden import hidden_cases, hidden_path

ROOT = Path(__file__).resolve().parent.parent
BASE_SEED = 2026


def _reference():
    path = ROOT / "course" / "solutions" / "06_loop_tuning.py"
    spec = importlib.util.spec_from_file_location("loop_tuning_solution", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.loop_tuning


def _timed(run):
    start = time.perf_counter()
    result = run()
    return result, time.perf_counter() - start


def _verdict(result) -> str:
    failed = f": {result.messages[0][:60]}..." if result.messages else ""
    return f"{result.status} {result.passed_checks}/{result.checks}{failed}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--students", type=int, default=20)
    args = parser.parse_args(argv)
    exercise = find_exercise("loop_tuning")
    reference = _reference()
    path = hidden_path(ROOT / "course" / "hidden", exercise)
    print(f"| student | seed | box kg | hidden box kg | defaults | reference | reference, hidden | grade s "
          f"(limit {exercise.timeout_s:g}) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    ok, slowest = True, 0.0
    for i in range(args.students):
        seed = student_seed(BASE_SEED, f"s{i:02d}")
        defaults, _ = _timed(lambda: check_loop_tuning(lambda m: default_values(), seed=seed))
        visible, t_visible = _timed(lambda: check_loop_tuning(reference, seed=seed))
        cases, t_draw = _timed(lambda: hidden_cases(path, seed))
        with withheld(exercise.check.answers()):
            hidden, t_hidden = _timed(lambda: exercise.check.judge(reference, cases))
        grade_s = t_visible + t_draw + t_hidden
        slowest = max(slowest, grade_s)
        ok &= not defaults.passed and visible.passed and hidden.passed and grade_s < exercise.timeout_s
        box = draw_mass(np.random.default_rng(seed))  # as the worker draws the visible cases
        print(f"| s{i:02d} | {seed} | {box:.1f} | {cases[0].loop.object_mass_kg:.1f} | {_verdict(defaults)} | "
              f"{_verdict(visible)} | {_verdict(hidden)} | {grade_s:.1f} |", flush=True)
    print(f"\nslowest grade {slowest:.1f} s of {exercise.timeout_s:g} s; "
          f"{'defaults fail and the reference passes on every seed' if ok else 'NOT as required on some seed'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
