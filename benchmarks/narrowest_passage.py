"""Narrowest passage: how close the pipeline (plan + closed loop) comes to the geometric bound.

    .venv/bin/python benchmarks/narrowest_passage.py --out /tmp/narrow            # N = 2, 3, 4 x 3 shapes x 2
    .venv/bin/python benchmarks/narrowest_passage.py --short --out /tmp/narrow    # N = 2, slot, default only

For each team size N, passage shape (`square`: a slot through a barrier 1 m thick; `triangle`;
`trapezoid`) and formulation (`default`: the scenario's defaults, the reach band with the paper's
formulation as fallback; `paper`: the paper's formulation alone), the world is data/wall_gap.yaml's
task (the object from x = -3 m to x = +3 m at 0.6 m in 30 s, clearance >= 0.25 m) through one barrier
across the whole workspace with the passage at y = 0. The bound is `narrowest_traversal` for the team
and the passage (every base and the object cross the narrowest section); `narrowest_static` (the
object's centre on it, the bases anywhere) is printed beside it. The pipeline's narrowest width is
bisected: first 1.15 x bound (the target); passed, the bisection runs between the bound and it; failed,
the width grows by 15 % of the bound until it passes (at most `--widest` x bound). A width passes when
`plan_offline` plans it and the closed loop (`run_job`, no Meshcat) succeeds. `--short` tries N = 2, the
slot, the default formulation and the target width only.

Prints one row per (N, shape, formulation): both bounds, the narrowest width passed, its ratio to each,
the widths tried; DIR gets `trials.csv` (every width tried: outcome, reason, times) and, with --figure,
success against width / bound.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd
from world_suite import markdown  # this folder is the script's sys.path[0]

from mmtrack.app.run import run_job
from mmtrack.config.scenario import read_yaml, scenario_from_dict
from mmtrack.planning.passages import narrowest_static, narrowest_traversal, piece_vertices
from mmtrack.planning.plan import plan_offline

DATA = Path(__file__).resolve().parent.parent / "data"
TARGET = 1.15  # narrowest passed / bound
DEPTH, HALF_WORKSPACE = 1.0, 4.5  # m: the barrier's thickness along x, the workspace's half-width in y
CLEARANCE = 0.25  # m, the task's G[0, 30](clearance >= c): the object's centre, 0.05 m beyond its half-width
FORMULATIONS = {"default": {}, "paper": {"formulation": "paper", "fallback_formulation": "none"}}


def passage_world(n_robots: int, shape: str, width: float, formulation: str) -> dict:
    """wall_gap.yaml's scenario mapping with one barrier across the workspace, its passage `width` (m) wide."""
    data = read_yaml(DATA / "wall_gap.yaml")
    data["name"] = f"narrow_{shape}_n{n_robots}_{formulation}_{width:.3f}"
    data["team"]["n_robots"] = n_robots
    data["workspace"]["y"] = [-HALF_WORKSPACE, HALF_WORKSPACE]
    data["obstacles"] = [
        {"name": f"{side}_piece", "height": 1.2,
         "polygon": piece_vertices(shape, 0.5, 0.0, DEPTH, sign * width / 2, sign * HALF_WORKSPACE)}
        for side, sign in (("north", 1.0), ("south", -1.0))]
    data["task"]["formula"] = f"G[28,30](norm(p - [3.0, 0, 0.6]) <= eps)\n& G[0,30](clearance >= {CLEARANCE})\n"
    data["footprint"] = {**data.get("footprint", {}), **FORMULATIONS[formulation]}
    return data


def trial(n_robots: int, shape: str, width: float, formulation: str, out: Path) -> dict:
    """Plan and run one width: its row of trials.csv."""
    scenario = scenario_from_dict(passage_world(n_robots, shape, width, formulation))
    row = {"n_robots": n_robots, "shape": shape, "formulation": formulation, "width_m": round(width, 4)}
    t0 = time.perf_counter()
    try:
        plan = plan_offline(scenario)
    except Exception as e:  # noqa: BLE001 - a planner failure is this width's outcome
        return row | {"passed": False, "stage": "plan", "reason": f"{type(e).__name__}: {str(e)[:300]}",
                      "plan_s": time.perf_counter() - t0}
    row["plan_s"] = time.perf_counter() - t0
    outcome = run_job(scenario, out / scenario.name, force=True, use_meshcat=False, show_progress=False, plan=plan)
    s = outcome.summary
    return row | {"passed": bool(s.success), "stage": "closed loop", "reason": "; ".join(s.failure_reasons),
                  "run_s": time.perf_counter() - t0 - row["plan_s"]}


def narrowest_passed(n_robots: int, shape: str, formulation: str, bound: float, out: Path, tolerance: float,
                     widest: float, short: bool) -> tuple[float | None, list[dict]]:
    """The narrowest width (m) passed (None if none up to widest x bound) and every trial."""
    trials: list[dict] = []

    def passes(w: float) -> bool:
        trials.append(trial(n_robots, shape, w, formulation, out))
        print(f"  N={n_robots} {shape} {formulation}: {w:.3f} m -> {'passed' if trials[-1]['passed'] else 'failed'}"
              f" ({trials[-1]['stage']}) {trials[-1]['reason'][:120]}", flush=True)
        return trials[-1]["passed"]

    hi, lo = TARGET * bound, bound  # lo: the widest width failed so far (the bound, before any)
    while not passes(hi):
        if short or hi + 0.15 * bound > widest * bound:
            return None, trials
        lo, hi = hi, hi + 0.15 * bound
    while not short and hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if passes(mid) else (mid, hi)
    return hi, trials


def figure(df: pd.DataFrame, path: Path) -> None:
    """Success against width / bound, one marker row per (N, shape, formulation), the bound at 1."""
    import matplotlib.pyplot as plt

    keys = sorted(df.groupby(["n_robots", "shape", "formulation"]).groups)
    fig, ax = plt.subplots(figsize=(7, 0.35 * len(keys) + 1.2))
    for k, key in enumerate(keys):
        t = df[(df.n_robots == key[0]) & (df["shape"] == key[1]) & (df.formulation == key[2])]
        r = t.width_m / t.bound_m
        ax.scatter(r[t.passed], [k] * int(t.passed.sum()), marker="o", color="tab:green")
        ax.scatter(r[~t.passed], [k] * int((~t.passed).sum()), marker="x", color="tab:red")
    ax.axvline(1.0, color="k", lw=1)
    ax.axvline(TARGET, color="k", ls="--", lw=1)
    ax.set_yticks(range(len(keys)), [f"N={n} {s} {f}" for n, s, f in keys])
    ax.set_xlabel("passage width / traversal bound (o passed, x failed; dashed: target 1.15)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the runs and trials.csv")
    ap.add_argument("--short", action="store_true", help="N = 2, the slot, the default formulation, 1.15 x bound")
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--shapes", nargs="+", default=["square", "triangle", "trapezoid"])
    ap.add_argument("--formulations", nargs="+", default=list(FORMULATIONS), choices=list(FORMULATIONS))
    ap.add_argument("--tolerance", type=float, default=0.03, help="m, the bisection's bracket")
    ap.add_argument("--widest", type=float, default=1.6, help="the widest width tried, x bound")
    ap.add_argument("--figure", type=Path, help="PNG of success against width / bound")
    a = ap.parse_args()
    cases = [(2, "square", "default")] if a.short else [
        (n, s, f) for n in a.robots for s in a.shapes for f in a.formulations]
    a.out.mkdir(parents=True, exist_ok=True)
    rows, trials = [], []
    for n, shape, formulation in cases:
        scenario = scenario_from_dict(passage_world(n, shape, 1.0, formulation))
        static, bound = narrowest_static(scenario, shape), narrowest_traversal(scenario, shape)
        passed, tried = narrowest_passed(n, shape, formulation, bound.width, a.out, a.tolerance, a.widest, a.short)
        trials += [t | {"bound_m": bound.width, "static_m": static.width} for t in tried]
        rows.append({"N": n, "shape": shape, "formulation": formulation, "static_m": round(static.width, 3),
                     "bound_m": round(bound.width, 3), "bound_s": round(bound.seconds, 1),
                     "narrowest_passed_m": passed and round(passed, 3),
                     "ratio": passed and round(passed / bound.width, 3),
                     "ratio_static": passed and round(passed / static.width, 3), "widths_tried": len(tried)})
        print(pd.DataFrame(rows[-1:]).to_string(index=False), flush=True)
    df = pd.DataFrame(trials)
    df.to_csv(a.out / "trials.csv", index=False)
    print("\n" + markdown(pd.DataFrame(rows)))
    if a.figure:
        figure(df, a.figure)


if __name__ == "__main__":
    main()
