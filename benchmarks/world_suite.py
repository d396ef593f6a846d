"""World suite: plan a batch of generated worlds and data/*.yaml, then run the closed loop on a subset.

    .venv/bin/python benchmarks/world_suite.py --workers 0 --out runs/world_suite   # 36 worlds, data/*.yaml, 15 runs
    .venv/bin/python benchmarks/world_suite.py --worlds 6 --closed-loop 0 --out /tmp/suite
    .venv/bin/python benchmarks/world_suite.py --passages 3 4 --closed-loop 0 --no-data --out /tmp/suite34
    .venv/bin/python benchmarks/world_suite.py --margin 0.1 --passages 4 --worlds 8 --no-data --out /tmp/m10k4

Worlds (deterministic): world i = 0..W-1 is `build_world(first_seed + i, N, K, kind)` with kind
TASK_KINDS[i % 6], N = T[(i // 6) % len(T)] for T = `--n-robots` (default 2 3 4) and
K = P[(i // (6 len(T))) % len(P)] for P = `--passages` (default 1 2), so 36 worlds hold every (kind, N, K)
once and any 18 consecutive ones every (kind, N); `--margin M` makes each passage M above the bound
(`mmtrack world --margin`);
then every data/*.yaml. Each is
planned by `plan_offline` (MAPS^2, smoothing, footprints, footprint-aware re-plans); a failure is
recorded with its one-line reason and the suite goes on. The closed loop (`mmtrack.app.run.run_job` on
the plan just made, no Meshcat) runs on `--closed-loop` of the planned scenarios up to
`--max-horizon`, taking the N of `--n-robots` (2 to 6) in turn and, for each, the least represented task kind so
far, then the shortest horizon.

DIR gets, per scenario, `<name>/scenario.yaml`, `<name>/plan/` (the plan's files) or
`<name>/plan_error.txt`, and `<name>/run/` (an `mmtrack run` folder) for the closed-loop subset;
`results.csv` (one row per scenario) and `results.md` (the tables printed at the end: targets,
per task kind, per N, per scenario). Ctrl-C stops the suite and keeps what finished.

Targets (issue 12): plan success >= 95 %, closed-loop success >= 90 %, IK p99 < 50 ms (budget 10)
on every closed-loop world.
"""
from __future__ import annotations

import argparse
import shutil
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from mmtrack.app.run import EXIT_INTERRUPTED, run_job
from mmtrack.config.scenario import Scenario, load_scenario
from mmtrack.core.atomic import atomic_dir
from mmtrack.planning.plan import OfflinePlan, plan_offline, write_plan_files
from mmtrack.studies.worlds import MAX_PASSAGES, MAX_ROBOTS, TASK_KINDS, build_world

DATA = Path(__file__).resolve().parent.parent / "data"
PLAN_TARGET, CLOSED_LOOP_TARGET, IK_P99_TARGET_MS = 0.95, 0.90, 50.0
CLOSED_LOOP_SHOWN = ("robustness_executed", "min_obstacle_distance_m", "ik_p50_ms", "ik_p99_ms", "rtf")


@dataclass(frozen=True)
class Entry:
    """One scenario of the suite: a generated world (N, K, kind) or a data file."""

    name: str
    n_robots: int
    passages: int | None  # K of a generated world
    kind: str  # task kind, or "data"
    yaml_text: str  # what scenario.yaml of its folder holds
    scenario: Scenario


def world_specs(count: int, first_seed: int = 0, passages: tuple[int, ...] = (1, 2), teams: tuple[int, ...] = (2, 3, 4)
                ) -> list[tuple[int, int, int, str]]:
    """(seed, N, K, kind) of the suite's generated worlds, in order (see the module docstring)."""
    n = len(TASK_KINDS)
    return [(first_seed + i, teams[(i // n) % len(teams)], passages[(i // (n * len(teams))) % len(passages)],
             TASK_KINDS[i % n]) for i in range(count)]


def suite_entries(count: int, first_seed: int = 0, data: bool = True, passages: tuple[int, ...] = (1, 2),
                  margin: float | None = None, teams: tuple[int, ...] = (2, 3, 4)) -> list[Entry]:
    """The generated worlds of `world_specs` (passages `margin` above the bound, `mmtrack world --margin`; None:
    the generator's default), then every data/*.yaml (if `data`)."""
    out = []
    for seed, n, k, kind in world_specs(count, first_seed, passages, teams):
        world = build_world(seed, n, k, kind, **({} if margin is None else {"margin": margin}))
        out.append(Entry(world.scenario["name"], n, k, kind, world.to_yaml(), world.to_scenario()))
    for path in sorted(DATA.glob("*.yaml")) if data else []:
        s = load_scenario(path)
        out.append(Entry(path.stem, s.team.n_robots, None, "data", path.read_text(), s))
    return out


def plan_row(entry: Entry, folder: Path) -> tuple[dict, OfflinePlan | None]:
    """Plan `entry` into folder/plan (or folder/plan_error.txt): its row of the table and the plan."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.yaml").write_text(entry.yaml_text)
    row = {"scenario": entry.name, "kind": entry.kind, "n_robots": entry.n_robots, "passages": entry.passages}
    scenario = entry.scenario
    row["horizon_s"] = scenario.task.horizon
    t0 = time.perf_counter()
    try:
        plan = plan_offline(scenario)
    except Exception as e:  # noqa: BLE001 - a planner failure (or a bug) is recorded, the suite goes on
        _reraise_interrupt(e)
        planner = type(e).__name__ in ("Maps2Error", "SmoothingError", "FootprintInfeasible", "ScenarioError")
        reason = str(e).splitlines()[0] if str(e) else ""
        row |= {"plan": "failed" if planner else "error", "plan_time_s": time.perf_counter() - t0,
                "replans": len(getattr(e, "replans", ())), "maps2_time_s": float("nan"),
                "footprint_time_s": float("nan"), "robustness_plan": float("nan"),
                "plan_reason": f"{type(e).__name__}: {reason}"}
        (folder / "plan_error.txt").write_text(row["plan_reason"] + "\n")
        shutil.rmtree(folder / "plan", ignore_errors=True)
        return row, None
    s = plan.summary()
    row |= {"plan": "ok", "plan_time_s": time.perf_counter() - t0, "replans": len(plan.replans),
            "maps2_time_s": s["maps2_time_s"], "footprint_time_s": s["footprint_time_s"],
            "robustness_plan": s["stl_robustness_plan"], "plan_reason": ""}
    (folder / "plan_error.txt").unlink(missing_ok=True)
    with atomic_dir(folder / "plan", "replace") as tmp:
        write_plan_files(plan, tmp)
    return row, plan


def _reraise_interrupt(e: Exception) -> None:
    """Ctrl-C inside a SNOPT callback reaches Python as Drake's RuntimeError naming KeyboardInterrupt:
    raise it as what it is, so that the suite stops."""
    if "KeyboardInterrupt" in str(e):
        raise KeyboardInterrupt from e


def closed_loop_subset(rows: list[dict], count: int, max_horizon: float, teams: tuple[int, ...] = (2, 3, 4)
                       ) -> list[str]:
    """Names of `count` planned scenarios of horizon <= max_horizon (s): N in `teams` in turn, each
    time the one whose task kind is the least represented among those chosen, then the shortest
    horizon (ties by name); fewer if fewer qualify."""
    left = [r for r in rows if r["plan"] == "ok" and r["horizon_s"] <= max_horizon]
    chosen: list[dict] = []
    while len(chosen) < count and left:
        for n in teams:
            pool = [r for r in left if r["n_robots"] == n]
            if pool and len(chosen) < count:
                kinds = Counter(r["kind"] for r in chosen)
                best = min(pool, key=lambda r: (kinds[r["kind"]], r["horizon_s"], r["scenario"]))
                chosen.append(best)
                left.remove(best)
    return [r["scenario"] for r in chosen]


def closed_loop_row(entry: Entry, plan: OfflinePlan, folder: Path, workers: int) -> tuple[dict, bool]:
    """Run the closed loop on `plan` into folder/run: the figures for the table, and whether it was
    interrupted (Ctrl-C)."""
    try:
        outcome = run_job(entry.scenario, folder / "run", force=True, use_meshcat=False, workers=workers,
                          show_progress=False, plan=plan)
    except Exception as e:  # noqa: BLE001 - a crash of one run is recorded, the suite goes on
        _reraise_interrupt(e)
        return {"closed_loop": "error", "cl_reason": f"{type(e).__name__}: {str(e).splitlines()[0]}"}, False
    s, e = outcome.summary, outcome.summary.execution
    figures = {"closed_loop": "ok" if s.success else "failed", "robustness_executed": e.stl_robustness_executed,
            "min_obstacle_distance_m": e.min_obstacle_distance_m, "ik_p50_ms": e.ik_solve_ms_p50,
            "ik_p99_ms": e.ik_solve_ms_p99, "ik_failures": e.ik_failures, "rtf": e.real_time_factor,
            "cl_wall_s": e.wall_time_s, "cl_reason": "; ".join(s.failure_reasons)}
    return figures, outcome.exit_code == EXIT_INTERRUPTED


def _median_max(x: pd.Series) -> str:
    x = x.dropna()
    return f"{x.median():.1f} / {x.max():.1f}" if len(x) else "-"


def group_table(df: pd.DataFrame, by: str) -> pd.DataFrame:
    """Per value of `by`: planned k/n, MAPS^2, footprint and whole-plan time (median / max, s), re-plans."""
    rows = []
    for key, g in df.groupby(by, sort=False):
        ok = g[g.plan == "ok"]
        rows.append({by: key, "planned": f"{len(ok)}/{len(g)}", "maps2 s": _median_max(ok.maps2_time_s),
                     "footprint s": _median_max(ok.footprint_time_s), "plan s": _median_max(g.plan_time_s),
                     "re-plans": int(g.replans.sum())})
    return pd.DataFrame(rows)


def targets_table(df: pd.DataFrame) -> pd.DataFrame:
    """The issue's targets, the suite's figures and whether they are met."""
    ok = df[df.plan == "ok"]
    plan_rate = len(ok) / len(df)
    rows = [("plan success", f"{len(ok)}/{len(df)} ({100 * plan_rate:.0f} %)", ">= 95 %", plan_rate >= PLAN_TARGET),
            ("MAPS^2 time, median / max", f"{_median_max(ok.maps2_time_s)} s", "", None),
            ("footprint time, median / max", f"{_median_max(ok.footprint_time_s)} s", "", None),
            ("whole plan (re-plans included), median / max", f"{_median_max(df.plan_time_s)} s", "", None),
            ("re-plans (worlds with any)", f"{int(df.replans.sum())} ({int((df.replans > 0).sum())})", "", None)]
    cl = df[df.closed_loop.notna()] if "closed_loop" in df else df.iloc[:0]
    if len(cl):
        rate = float((cl.closed_loop == "ok").mean())
        p99 = cl.ik_p99_ms.dropna()
        rows += [("closed-loop success", f"{int((cl.closed_loop == 'ok').sum())}/{len(cl)} ({100 * rate:.0f} %)",
                  ">= 90 %", rate >= CLOSED_LOOP_TARGET),
                 ("executed robustness, min / median",
                  f"{cl.robustness_executed.min():.3f} / {cl.robustness_executed.median():.3f}", "> 0", None),
                 ("min obstacle distance, min", f"{cl.min_obstacle_distance_m.min():.3f} m", "> 0", None),
                 ("IK p99, max over worlds", f"{p99.max():.1f} ms" if len(p99) else "-", "< 50 ms on every world",
                  bool(len(p99)) and bool((p99 < IK_P99_TARGET_MS).all()) and len(p99) == len(cl))]
    return pd.DataFrame([{"figure": f, "value": v, "target": t, "met": "" if m is None else ("yes" if m else "NO")}
                         for f, v, t, m in rows])


def markdown(df: pd.DataFrame) -> str:
    """A GitHub markdown table of `df` (cells as printed; NaN as '-')."""
    cells = df.astype(object).where(df.notna(), "-")
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in cells.itertuples(index=False)]
    return "\n".join(lines)


def _cell(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def report(df: pd.DataFrame, command: str) -> str:
    """The tables, as markdown: targets, per task kind, per N, per scenario."""
    per_world = ["scenario", "plan", "horizon_s", "plan_time_s", "maps2_time_s", "footprint_time_s", "replans",
                 "closed_loop", "robustness_executed", "min_obstacle_distance_m", "ik_p99_ms", "plan_reason",
                 "cl_reason"]
    parts = [f"`{command}`", "", markdown(targets_table(df)), "", markdown(group_table(df, "kind")), "",
             markdown(group_table(df, "n_robots")), "", markdown(df[[c for c in per_world if c in df]])]
    return "\n".join(parts) + "\n"


def plan_line(row: dict) -> str:
    if row["plan"] == "ok":
        verdict = (f"ok, robustness {row['robustness_plan']:.3f}, MAPS^2 {row['maps2_time_s']:.1f} s, "
                   f"footprints {row['footprint_time_s']:.1f} s, {row['replans']} re-plans")
    else:
        verdict = f"{row['plan'].upper()}: {row['plan_reason']}"
    return f"{row['scenario']:<28} {row['plan_time_s']:6.1f} s  {verdict}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=36, help="how many generated worlds (36: every kind, N, K once)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--closed-loop", type=int, default=15, metavar="K",
                    help="how many planned scenarios get a closed loop")
    ap.add_argument("--max-horizon", type=float, default=100.0,
                    help="longest task horizon (s) of a closed-loop scenario")
    ap.add_argument("--workers", type=int, choices=(0, 1), default=1,
                    help="IK worker processes of each closed loop (0: solve in the simulation's process)")
    ap.add_argument("--passages", type=int, nargs="+", default=[1, 2], metavar="K", choices=range(1, MAX_PASSAGES + 1),
                    help="barrier counts of the generated worlds, 6 per team size each in turn (default 1 2)")
    ap.add_argument("--n-robots", type=int, nargs="+", default=[2, 3, 4], metavar="N", choices=range(2, MAX_ROBOTS + 1),
                    help="team sizes of the generated worlds, 6 worlds (one per kind) each in turn (default 2 3 4)")
    ap.add_argument("--margin", type=float, metavar="M",
                    help="passages M (a fraction) above the bound, as `mmtrack world --margin M` (default: as it)")
    ap.add_argument("--no-data", action="store_true", help="leave out data/*.yaml")
    ap.add_argument("--out", type=Path, default=Path("runs/world_suite"))
    args = ap.parse_args()
    command = "python benchmarks/world_suite.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}"
        for k, v in vars(args).items() if k != "no_data" and v is not None) + " --no-data" * args.no_data
    entries = {e.name: e for e in suite_entries(args.worlds, args.first_seed, not args.no_data, tuple(args.passages),
                                                args.margin, tuple(args.n_robots))}
    rows: dict[str, dict] = {}
    plans: dict[str, OfflinePlan] = {}
    try:
        for name, entry in entries.items():
            rows[name], plan = plan_row(entry, args.out / name)
            if plan is not None:
                plans[name] = plan
            print(plan_line(rows[name]), flush=True)
        for name in closed_loop_subset(list(rows.values()), args.closed_loop, args.max_horizon,
                                       tuple(args.n_robots)):
            t0 = time.perf_counter()
            figures, interrupted = closed_loop_row(entries[name], plans[name], args.out / name, args.workers)
            rows[name] |= figures
            print(f"{name:<28} closed loop {figures['closed_loop']} in {time.perf_counter() - t0:.0f} s: "
                  + ", ".join(f"{k} {_cell(figures[k])}" for k in CLOSED_LOOP_SHOWN if k in figures)
                  + f" {figures['cl_reason']}", flush=True)
            if interrupted:
                break
    except KeyboardInterrupt:
        print("interrupted: the tables hold what finished")
    if not rows:
        return
    df = pd.DataFrame(list(rows.values()))
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "results.csv", index=False)
    text = report(df, command)
    (args.out / "results.md").write_text(text)
    with pd.option_context("display.width", 200, "display.max_columns", 20, "display.max_colwidth", 60):
        print()
        print(targets_table(df).to_string(index=False))
        print()
        print(group_table(df, "kind").to_string(index=False))
        print()
        print(group_table(df, "n_robots").to_string(index=False))
    print(f"\n{args.out / 'results.md'}, {args.out / 'results.csv'}")


if __name__ == "__main__":
    main()
