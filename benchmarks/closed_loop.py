"""Closed-loop speed: real-time factor and IK solve times (not a test; prints a table).

    .venv/bin/python benchmarks/closed_loop.py                 # the paper's task, 3 runs, + N and horizon sweeps
    .venv/bin/python benchmarks/closed_loop.py --runs 1 --quick

Target: the full 250 s paper task at a real-time factor of at least 2 on a 2-core machine, with
the IK solved ahead in a second process (`workers=1`).
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from mmtrack.config.scenario import load_scenario
from mmtrack.evaluation import judge
from mmtrack.planning.plan import plan_offline
from mmtrack.sim.closed_loop import simulate_closed_loop

DATA = Path(__file__).resolve().parent.parent / "data"


def measure(scenario, until: float | None, workers: int, verdict: bool = False) -> dict:
    """One planned and simulated run's figures: its planning times (`maps2_time_s`, `footprint_time_s`) and
    speed; `verdict`: also judged (`success`, `failure_reasons` as in summary.json; the judge's time is not
    in `wall_s`)."""
    plan = plan_offline(scenario)
    samples = plan.samples()
    result = simulate_closed_loop(scenario, samples, until=until, workers=workers)
    ms = 1000 * np.array([s.record.wall_time for s in result.ik_steps if s.k > 0])
    summary = plan.summary()
    judged = {"maps2_time_s": summary["maps2_time_s"], "footprint_time_s": summary["footprint_time_s"]}
    if verdict:
        ok, why = judge.is_success(judge.judge(scenario, samples, result).execution)
        judged |= {"success": ok, "failure_reasons": why}
    return judged | {
        "sim_s": result.sim_time_s,
        "wall_s": result.wall_time_s,
        "rtf": result.sim_time_s / result.wall_time_s,
        "ik_p50_ms": float(np.percentile(ms, 50)),
        "ik_p99_ms": float(np.percentile(ms, 99)),
        "ik_failures": int(sum(not s.record.success for s in result.ik_steps if s.k > 0)),
        "ik_wait_s": result.ik_wait_s,
    }


def row(label: str, runs: list[dict]) -> str:
    rtf = [r["rtf"] for r in runs]
    spread = f"{min(rtf):.2f}-{max(rtf):.2f}" if len(rtf) > 1 else f"{rtf[0]:.2f}"
    return (f"{label:<28} {runs[0]['sim_s']:>6.0f} {statistics.median(rtf):>6.2f} {spread:>11} "
            f"{statistics.median(r['ik_p50_ms'] for r in runs):>7.1f} "
            f"{statistics.median(r['ik_p99_ms'] for r in runs):>7.1f} "
            f"{statistics.median(r['ik_failures'] for r in runs):>5.0f} "
            f"{statistics.median(r['ik_wait_s'] for r in runs):>7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="repetitions of each case (machine noise)")
    ap.add_argument("--quick", action="store_true", help="only data/quick.yaml (the sweeps)")
    args = ap.parse_args()
    print(f"{'case':<28} {'sim s':>6} {'RTF':>6} {'RTF range':>11} {'IK p50':>7} {'IK p99':>7} {'fail':>5} "
          f"{'wait s':>7}")
    quick = load_scenario(DATA / "quick.yaml")
    if not args.quick:
        paper = load_scenario(DATA / "paper.yaml")
        print(row("paper, N=3, pipelined", [measure(paper, None, 1) for _ in range(args.runs)]))
        for horizon in (50.0, 125.0):
            print(row(f"paper, N=3, first {horizon:.0f} s", [measure(paper, horizon, 1) for _ in range(args.runs)]))
        print(row("paper, N=3, sequential IK", [measure(paper, 50.0, 0) for _ in range(max(1, args.runs // 2))]))
    for n in (2, 3, 4):
        s = dataclasses.replace(quick, team=dataclasses.replace(quick.team, n_robots=n))
        t0 = time.perf_counter()
        try:
            print(row(f"quick, N={n}, pipelined", [measure(s, None, 1) for _ in range(args.runs)]))
        except Exception as e:  # noqa: BLE001 - a team size the scenario does not suit: say so and go on
            print(f"quick, N={n}: {type(e).__name__}: {str(e).splitlines()[0]} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
