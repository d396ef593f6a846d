"""How long an unplannable world takes to fail, and what its error names: `footprint.time_budget_s`.

    .venv/bin/python benchmarks/time_budget.py                 # budgets 15 s and the default (90 s)
    .venv/bin/python benchmarks/time_budget.py --budgets 30

The world is data/wall_gap.yaml with its gap narrowed to 1.3 m (four robots: the bases cannot pass, the
object cannot keep more clearance), as in tests/test_plan_cli.py. Per budget, prints the wall time and
the process's CPU time of `mmtrack plan` (CLI entry, in this process) until it exits 2, the CPU time its
error reports spent (the budget is CPU time), and the error. The overrun past the budget is the work
between two checks (an SNOPT window, a MAPS^2 iteration) plus the error's static bound
(`passages.NEEDED_SOLVES` SNOPT solves at most, cached per process: the first budget pays it).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import re
import tempfile
import time
from pathlib import Path

from mmtrack.app.cli import main
from mmtrack.config.scenario import load_scenario

DATA = Path(__file__).resolve().parent.parent / "data"


def narrowed(folder: Path, budget_s: float) -> Path:
    """wall_gap.yaml with a 1.3 m gap and `footprint.time_budget_s` = budget_s, written into folder."""
    text = (DATA / "wall_gap.yaml").read_text().replace("3.85]", "3.65]").replace(
        "footprint: {n_steps: 60}", f"footprint: {{n_steps: 60, time_budget_s: {budget_s}}}")
    path = folder / "narrow.yaml"
    path.write_text(text)
    return path


def run(budget_s: float) -> tuple[int, float, float, str]:
    """(exit code, wall time (s), CPU time (s), stderr) of `mmtrack plan` on the narrowed world with budget_s."""
    with tempfile.TemporaryDirectory() as d:
        err = io.StringIO()
        start, cpu = time.perf_counter(), time.process_time()
        with contextlib.redirect_stderr(err):
            code = main(["plan", str(narrowed(Path(d), budget_s)), "--out", str(Path(d) / "plan")])
        return code, time.perf_counter() - start, time.process_time() - cpu, err.getvalue().strip()


def cli() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = load_scenario(DATA / "wall_gap.yaml").footprint.time_budget_s
    ap.add_argument("--budgets", type=float, nargs="+", default=[15.0, default], help="s (default: 15 and %(default)s)")
    args = ap.parse_args()
    print(f"{'budget s':>9} {'exit':>4} {'wall s':>7} {'CPU s':>7} {'spent s':>7}  error")
    for budget in args.budgets:
        code, wall, cpu, err = run(budget)
        spent = re.search(r"\((\d+) s spent\)", err)
        spent_s = spent.group(1) if spent else "-"
        print(f"{budget:9.0f} {code:4d} {wall:7.1f} {cpu:7.1f} {spent_s:>7}  {err.splitlines()[-1]}")


if __name__ == "__main__":
    cli()
