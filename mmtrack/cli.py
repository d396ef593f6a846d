"""Command line: `mmtrack check|plan|run SCENARIO ...` and `mmtrack world --seed S ... --out FILE`.

Exit codes: 0 success; 1 the run completed but failed the task (`run`); 2 user error;
130 interrupted (Ctrl-C; what was logged is kept).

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
    s = outcome.summary
    verdict = "success" if s["success"] else "FAILED: " + "; ".join(s["failure_reasons"])
    rho = s["stl_robustness_executed"]
    print(
        f"{args.out}: {verdict}\n"
        f"  executed robustness {rho if rho is None else round(rho, 4)}, min obstacle distance "
        f"{s['min_obstacle_distance_m']:.3f} m, min self distance {s['min_self_distance_m']:.3f} m, "
        f"object error max {100 * s['object_position_error_max_m']:.1f} cm, "
        f"RTF {s['real_time_factor']}, IK p99 {s['ik_solve_ms_p99']:.0f} ms"
    )
    return outcome.exit_code


# `mmtrack.worlds` names its arguments as the function does; the user typed these options.
_WORLD_OPTIONS = {"seed": "--seed", "n_robots": "--n-robots", "passages": "--passages", "task_kind": "--task"}


def _cmd_world(args: argparse.Namespace) -> int:
    from mmtrack.worlds import build_world, write_world

    try:
        world = build_world(args.seed, args.n_robots, args.passages, args.task)
        write_world(world, args.out, args.force)
    except ScenarioError as e:
        raise UserError(f"{_WORLD_OPTIONS.get(e.field, e.field)}: {e.reason}") from None
    except OSError as e:  # ours name the option; the system's (no permission, a file in the way) do not
        raise UserError(str(e) if e.errno is None else f"--out: cannot write {args.out}: {e.strerror}") from None
    s = world.scenario
    print(f"{args.out}: {s['name']}, {len(s['obstacles'])} obstacles, horizon {s['task']['horizon']} s")
    return 0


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

    p = sub.add_parser("world", help="generate a scenario: K barriers with one passage each and a task from a template")
    p.add_argument("--seed", type=int, required=True, help="the world's seed (same seed, same file)")
    p.add_argument("--n-robots", type=int, required=True, help="team size: 2, 3 or 4")
    p.add_argument("--passages", type=int, required=True, help="number of barriers, one passage each (1 to 6)")
    p.add_argument("--task", default="sequence",
                   help="task template: sequence (default), eventually, until, either, patrol or mixed")
    p.add_argument("--out", type=Path, required=True, help="scenario file to write (YAML)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=_cmd_world)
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
