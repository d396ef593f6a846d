"""Command line: `mmtrack check|plan|run|sweep SCENARIO ...`.

Exit codes: 0 success; 1 the run completed but failed the task (`run`), or a cell of a sweep
errored or timed out (`sweep`); 2 user error; 130 interrupted (Ctrl-C; what was logged, or the
sweep's finished cells, is kept).

User errors (bad scenario, bad arguments, refusing to overwrite) print one line
`mmtrack: error: <field>: <reason>` and exit 2, never a traceback.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mmtrack.scenario import ScenarioError, load_scenario


class UserError(Exception):
    """An error in what the user asked for; printed as one line, exit code 2."""


def _cmd_check(args: argparse.Namespace) -> int:
    from mmtrack.checks import check_scenario

    scenario = load_scenario(args.scenario)
    for line in check_scenario(scenario):
        print(line)
    print(f"{args.scenario}: OK")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from mmtrack.maps2 import Maps2Error
    from mmtrack.plan import run_plan
    from mmtrack.smoothing import SmoothingError

    scenario = load_scenario(args.scenario)
    try:
        summary = run_plan(scenario, args.out, args.force, args.seed)
    except (FileExistsError, Maps2Error, SmoothingError) as e:
        raise UserError(str(e)) from None
    print(
        f"{args.out}: phi robustness {summary['stl_robustness_plan']:.3f} "
        f"(MAPS^2 {summary['maps2_iterations']} iterations, {summary['maps2_time_s']:.2f} s, seed {summary['seed']})"
    )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from mmtrack.maps2 import Maps2Error
    from mmtrack.run import run_job
    from mmtrack.smoothing import SmoothingError

    scenario = load_scenario(args.scenario)
    if args.until is not None and args.until <= 0:
        raise UserError(f"--until: must be positive, got {args.until}")
    try:
        outcome = run_job(scenario, args.out, force=args.force, seed=args.seed, until=args.until,
                          use_meshcat=not args.no_meshcat, workers=args.workers, show_progress=not args.quiet)
    except (FileExistsError, Maps2Error, SmoothingError) as e:
        raise UserError(str(e)) from None
    s, e = outcome.summary, outcome.summary.execution
    verdict = "success" if s.success else "FAILED: " + "; ".join(s.failure_reasons)
    rho = e.stl_robustness_executed
    print(
        f"{args.out}: {verdict}\n"
        f"  executed robustness {rho if rho is None else round(rho, 4)}, min obstacle distance "
        f"{e.min_obstacle_distance_m:.3f} m, min self distance {e.min_self_distance_m:.3f} m, "
        f"object error max {100 * e.object_position_error_max_m:.1f} cm, "
        f"RTF {e.real_time_factor}, IK p99 {e.ik_solve_ms_p99:.0f} ms"
    )
    return outcome.exit_code


def _cmd_sweep(args: argparse.Namespace) -> int:
    from mmtrack.run import EXIT_INTERRUPTED
    from mmtrack.sweep import FINISHED, STATUSES, run_sweep

    try:
        table = run_sweep(args.scenario, args.grid, args.out, workers=args.workers, scheduler=args.scheduler,
                          progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"mmtrack: interrupted: the finished cells are in {args.out / 'results.csv'}; "
              "rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    counts = table["status"].value_counts()
    print(f"{args.out}: {len(table)} cells, " + ", ".join(f"{counts.get(s, 0)} {s}" for s in STATUSES)
          + "; results.parquet, results.csv, figures/")
    return 0 if table["status"].isin(FINISHED).all() else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mmtrack", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate a scenario file and its world")
    p.add_argument("scenario", type=Path)
    p.set_defaults(func=_cmd_check)

    def planning_command(name: str, help: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help)
        p.add_argument("scenario", type=Path)
        p.add_argument("--out", type=Path, required=True, help="output directory")
        p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
        p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
        return p

    p = planning_command("plan", "plan the object's trajectory (MAPS^2, smoothing) and the footprints")
    p.set_defaults(func=_cmd_plan)

    p = planning_command("run", "plan, simulate the closed loop in Drake, judge and plot (the main job)")
    p.add_argument("--until", type=float, default=None, help="stop the simulation at this time (s)")
    p.add_argument("--no-meshcat", action="store_true", help="no Meshcat server and no recording.html")
    p.add_argument("--workers", type=int, default=1, choices=(0, 1),
                   help="1: solve the IK ahead in a second process (default); 0: in this process")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("sweep", help="run the scenario over a grid of parameter values (Dask), into one table")
    p.add_argument("scenario", type=Path)
    p.add_argument("--grid", type=Path, required=True, help="grid file: product and/or cells of scenario paths")
    p.add_argument("--out", type=Path, required=True, help="sweep folder (a rerun resumes it)")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers, one cell each (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://HOST:8786) whose workers run the cells")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, UserError) as e:
        print(f"mmtrack: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
