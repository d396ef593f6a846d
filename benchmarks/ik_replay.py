"""The online IK alone along a scenario's offline plan (not a test; prints one line a scenario and the
refusals' reasons): its solve times (median, p99, max) and the updates it refuses.

    .venv/bin/python benchmarks/ik_replay.py data/paper_differential.yaml [more scenario files]
    .venv/bin/python benchmarks/ik_replay.py w.yaml --window 190 230   # refusals counted in that window too

The IK never reads the plant, so a replay (`mmtrack.online.ik.run_references`: each update warm-started from
the previous target, the plan sampled at the IK's rate) gives the closed loop's IK work without the physics;
the closed loop's own figures differ a little (its references are the plan at the update times, and the
solve-ahead worker shares the machine with the simulation).
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from mmtrack.config.scenario import load_scenario
from mmtrack.model.initial import initial_configuration
from mmtrack.online.ik import OnlineIK, run_references
from mmtrack.planning.plan import plan_offline


def replay(path: str, window: tuple[float, float] | None) -> None:
    """Plan `path`, replay its IK, print the figures."""
    s = load_scenario(path)
    refs = plan_offline(s).samples(1.0 / s.ik.rate_hz)
    q0 = initial_configuration(s, refs.yaw[0]) if s.team.base.drive == "differential" else None
    start = time.perf_counter()
    records = run_references(OnlineIK(s, q0), refs)
    ms = np.array([r.wall_time for r in records]) * 1e3
    refused = [k for k, r in enumerate(records) if not r.success]
    line = (f"{path}: N = {s.team.n_robots}, {len(ms)} updates in {time.perf_counter() - start:.0f} s, solve p50 "
            f"{np.median(ms):.1f} / p99 {np.percentile(ms, 99):.1f} / max {ms.max():.1f} ms, {len(refused)} refused")
    if window is not None:
        line += f" ({sum(window[0] <= refs.t[k] <= window[1] for k in refused)} in t = {window[0]:g}-{window[1]:g} s)"
    print(line)
    for reason, n in Counter(records[k].reason.split(" (")[0] for k in refused).most_common(5):
        print(f"    {n:5d}  {reason}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="+", help="scenario files")
    ap.add_argument("--window", type=float, nargs=2, metavar=("T1", "T2"), help="s, count refusals in it too")
    args = ap.parse_args()
    for path in args.scenarios:
        replay(path, tuple(args.window) if args.window else None)


if __name__ == "__main__":
    main()
