"""How cost grows with the team (not a test; prints a table): per team size N and base drive, MAPS²'s and
the footprint planner's time, the closed loop's real-time factor and the IK's median and p99 solve time.

    .venv/bin/python benchmarks/team_scaling.py                    # N = 2..6, every drive the scenario has
    .venv/bin/python benchmarks/team_scaling.py --n 2 6 --runs 1   # the smallest and largest team
    .venv/bin/python benchmarks/team_scaling.py --arms mixed --runs 1   # teams of Pandas and UR5s

Teams: N = 2, 3, 4 in the paper's ring around quick.yaml's 0.5 m box (one passage, 1.6 m gap); N = 4, 5, 6
in two rows along data/beam.yaml's 1.8 m beam (a 1.9 m gap). Both worlds are 20-24 s tasks, so one row takes
under a minute on an idle 2-core machine. Arms (`--arms`): `panda` every robot a Panda; `mixed` the last
ceil(N/3) robots UR5s, the others Pandas (N = 3: two Pandas and a UR5, as data/mixed.yaml; N = 6: four and
two). Each run is judged as `mmtrack run` judges it: `ok` is its verdict, a failed run's first reason follows.
Targets (issue 26): IK p99 < 50 ms at budget 10 for N <= 4, < 100 ms for N = 6. Timings on a loaded machine
are not figures: run it alone.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from closed_loop import measure

from mmtrack.config.scenario import read_yaml, scenario_from_dict, set_path

DATA = Path(__file__).resolve().parent.parent / "data"
CASES = [("quick", "ring", n) for n in (2, 3, 4)] + [("beam", "rows", n) for n in (4, 5, 6)]


def arm_names(arms: str, n: int) -> list[str]:
    """Each robot's arm of an `--arms` team of n robots."""
    n_ur5 = 0 if arms == "panda" else -(-n // 3)
    return ["panda"] * (n - n_ur5) + ["ur5"] * n_ur5


def scenario(world: str, n: int, drive: str | None, arms: str = "panda"):
    """`world`'s scenario with N = n robots of `arms` (`arm_names`; and the bases' drive, if given)."""
    data = read_yaml(DATA / f"{world}.yaml")
    set_path(data, "team.n_robots", n)
    set_path(data, "team.robots", [{"arm": a} for a in arm_names(arms, n)])
    if drive is not None:
        set_path(data, "team.base.drive", drive)
    return scenario_from_dict(data, source=f"{world} N={n}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=[2, 3, 4, 5, 6], help="team sizes")
    ap.add_argument("--runs", type=int, default=2, help="closed loops per row (the medians are printed)")
    ap.add_argument("--drive", nargs="*", default=[None], help="team.base.drive values (default: the scenario's)")
    ap.add_argument("--arms", nargs="*", default=["panda"], choices=["panda", "mixed"], help="the teams' arms")
    args = ap.parse_args()
    print(f"{'world':<6} {'layout':<6} {'N':>2} {'arms':<6} {'drive':<12} {'MAPS2 s':>8} {'footpr. s':>9} "
          f"{'RTF':>5} {'IK p50':>7} {'IK p99':>7} {'fail':>5} ok")
    for world, layout, n in CASES:
        for arms, drive in ((a, d) for a in args.arms for d in args.drive if n in args.n):
            print(case_row(world, layout, n, arms, drive, args.runs), flush=True)


def case_row(world: str, layout: str, n: int, arms: str, drive: str | None, n_runs: int) -> str:
    """One line of the table: the medians of `n_runs` closed loops, or why the case did not plan or run."""
    label = f"{world:<6} {layout:<6} {n:>2} {arms:<6} {drive or 'default':<12}"
    s = scenario(world, n, drive, arms)
    t0 = time.perf_counter()
    try:
        runs = [measure(s, None, 1, verdict=True) for _ in range(n_runs)]
    except Exception as e:  # noqa: BLE001 - a case that does not plan or run: say so and go on
        return f"{label} {type(e).__name__}: {str(e).splitlines()[0]} ({time.perf_counter() - t0:.0f} s)"
    med = {k: statistics.median(r[k] for r in runs)
           for k in ("maps2_time_s", "footprint_time_s", "rtf", "ik_p50_ms", "ik_p99_ms", "ik_failures")}
    failed = [r for r in runs if not r["success"]]
    verdict = f"{len(runs) - len(failed)}/{len(runs)}" + (f" ({failed[0]['failure_reasons'][0]})" if failed else "")
    return (f"{label} {med['maps2_time_s']:>8.2f} {med['footprint_time_s']:>9.2f} {med['rtf']:>5.2f} "
            f"{med['ik_p50_ms']:>7.1f} {med['ik_p99_ms']:>7.1f} {med['ik_failures']:>5.0f} {verdict}")


if __name__ == "__main__":
    main()
