"""Grading outside the notebook: run the checkers on the functions that submissions define
(.py files whole, or the cells of notebooks tagged `exercise`)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from mmtrack.exercises.registry import EXERCISE_TAG, EXERCISES, Exercise
from mmtrack.exercises.report import CheckResult


def exercise_sources(path: Path) -> str:
    """The code a submission defines: a .py file whole, or a notebook's cells tagged `exercise`."""
    text = Path(path).read_text()
    if Path(path).suffix != ".ipynb":
        return text
    cells = json.loads(text)["cells"]
    return "\n\n".join("".join(c["source"]) for c in cells if EXERCISE_TAG in c.get("metadata", {}).get("tags", []))


def check_file(path: Path) -> list[tuple[Exercise, CheckResult]]:
    """Run the checker of every exercise function that `path` defines."""
    namespace: dict[str, Any] = {"__name__": "submission"}
    exec(compile(exercise_sources(path), str(path), "exec"), namespace)  # noqa: S102 - grading student code
    return [(ex, ex.check(namespace[ex.function])) for ex in EXERCISES if callable(namespace.get(ex.function))]


def main(argv: list[str] | None = None) -> int:
    """Grade every file; print one result per exercise found; 0 when all of them pass, else 1."""
    parser = argparse.ArgumentParser(
        prog="python -m mmtrack.exercises", description="Check students' exercise functions (.py files or notebooks)."
    )
    parser.add_argument("files", nargs="+", type=Path)
    args = parser.parse_args(argv)
    ok = True
    for path in args.files:
        try:
            results = check_file(path)
        except Exception as e:  # noqa: BLE001 - a submission that does not even run
            print(f"{path}: could not run its exercise code: {type(e).__name__}: {e}")
            ok = False
            continue
        if not results:
            print(f"{path}: defines none of {', '.join(ex.function for ex in EXERCISES)}")
            ok = False
        for ex, result in results:
            print(f"{path} [{ex.notebook} {ex.function}] {result}")
            ok &= result.passed
    return 0 if ok else 1

