"""The mmtrack command line: check, plan, run and sweep a scenario; generate a world; grade; build a course.

`mmtrack check|plan|run|sweep SCENARIO ...` (SCENARIO: a YAML file, or a shipped scenario by name:
`paper`, `quick`), `mmtrack world --seed S ... --out FILE`, `mmtrack examples --out DIR` and
`mmtrack notebooks --out DIR` (the shipped scenarios and notebooks, to copy and edit), `mmtrack upgrade
FILE` (a scenario of an older format rewritten in the current one),
`mmtrack grade SUBMISSION...`, `mmtrack course build --out DIR`, `mmtrack course sync-notebooks` (the
course file's grading terms into the notebooks) and `mmtrack course collect-written SUBMISSION... --out DIR`.

Exit codes: 0 success; 1 the run completed but failed the task (`run`), a cell of a sweep errored
or timed out (`sweep`), not every exercise graded passed (`grade`), a notebook's terms are out of date
(`course sync-notebooks --check`) or a written answer is missing (`course collect-written`); 2 user error; 130
interrupted (Ctrl-C; what was logged, or the sweep's finished cells, is kept).

User errors (bad scenario, bad arguments, refusing to overwrite) print one line
`mmtrack: error: <field>: <reason>` and exit 2, never a traceback.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn

from mmtrack.config.scenario import ScenarioError, load_scenario


class UserError(Exception):
    """An error in what the user asked for; printed as one line, exit code 2."""


def _cmd_check(args: argparse.Namespace) -> int:
    from mmtrack.app.checks import check_scenario

    scenario = load_scenario(args.scenario)
    for line in check_scenario(scenario):
        print(line)
    print(f"{args.scenario}: OK")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from mmtrack.planning.maps2 import Maps2Error
    from mmtrack.planning.plan import run_plan
    from mmtrack.planning.smoothing import SmoothingError

    scenario = load_scenario(args.scenario)
    try:
        summary = run_plan(scenario, args.out, args.force, args.seed, progress=print)
    except (FileExistsError, Maps2Error, SmoothingError) as e:
        raise UserError(str(e)) from None
    print(
        f"{args.out}: phi robustness {summary['stl_robustness_plan']:.3f} "
        f"(MAPS^2 {summary['maps2_iterations']} iterations, {summary['maps2_time_s']:.2f} s, seed {summary['seed']})"
    )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from mmtrack.app.run import run_job
    from mmtrack.planning.maps2 import Maps2Error
    from mmtrack.planning.smoothing import SmoothingError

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
    if s.success and e.stl_verdict == "undecided":
        verdict += f" on its {e.sim_time_s:g} s (the task undecided yet)"
    rho = e.stl_robustness_executed
    print(
        f"{args.out}: {verdict}\n"
        f"  executed robustness {rho if rho is None else round(rho, 4)}, min obstacle distance "
        f"{e.min_obstacle_distance_m:.3f} m, min self distance {e.min_self_distance_m:.3f} m, "
        f"object error max {100 * e.object_position_error_max_m:.1f} cm, "
        f"RTF {e.real_time_factor}, IK p99 {e.ik_solve_ms_p99:.0f} ms"
    )
    return outcome.exit_code


def _check_submissions(paths: list[Path], suffixes: tuple[str, ...]) -> None:
    """Each SUBMISSION exists and is a directory or a file of one of `suffixes`."""
    kinds = {".ipynb": "a notebook (.ipynb)", ".py": "a Python file (.py)"}
    for path in paths:
        if not path.exists():
            raise UserError(f"SUBMISSION: {path}: no such file or directory")
        if path.is_file() and path.suffix not in suffixes:
            raise UserError(f"SUBMISSION: {path}: not {' or '.join(kinds[s] for s in suffixes)}")


def _cmd_grade(args: argparse.Namespace) -> int:
    from mmtrack.course.course_file import CourseFileError, default_course, load_course
    from mmtrack.course.feedback import render
    from mmtrack.course.grade import Limits, grade_submissions
    from mmtrack.course.hidden import HiddenError, check_hidden
    from mmtrack.course.submission import SUFFIXES, student_id

    _check_submissions(args.submissions, SUFFIXES)
    if args.timeout is not None and args.timeout <= 0:
        raise UserError(f"--timeout: must be positive, got {args.timeout:g}")
    if args.memory is not None and args.memory <= 0:
        raise UserError(f"--memory: must be positive, got {args.memory}")
    if args.jobs < 1:
        raise UserError(f"--jobs: must be at least 1, got {args.jobs}")
    if args.student is not None and len(args.submissions) != 1:
        raise UserError(f"--student: names the student of one SUBMISSION, got {len(args.submissions)}")
    if args.format == "gradescope" and len(args.submissions) != 1:
        raise UserError(f"--format: gradescope's results.json holds one student's SUBMISSION, "
                        f"got {len(args.submissions)}")
    try:
        course = default_course() if args.course is None else load_course(args.course)
        assignment = None if args.assignment is None else course.assignment(args.assignment)
        if args.hidden is not None:
            check_hidden(args.hidden, course.exercises if assignment is None else assignment.exercises)
    except (CourseFileError, HiddenError) as e:
        raise UserError(str(e)) from None
    settings = course.settings if assignment is None else assignment.settings
    limits = Limits(args.timeout or settings.timeout_s, args.memory or settings.memory_mb)
    students = [(path, args.student or student_id(path)) for path in args.submissions]
    try:
        grades = grade_submissions(students, args.seed, limits, args.hidden, course, assignment, args.jobs)
    except KeyboardInterrupt:
        from mmtrack.app.run import EXIT_INTERRUPTED

        print("mmtrack: interrupted: every grading process was ended; no grades written", file=sys.stderr)
        return EXIT_INTERRUPTED
    sys.stdout.write(render(grades, args.format, settings.hidden_visibility))
    return 0 if all(g.passed for g in grades) else 1


def _cmd_course_build(args: argparse.Namespace) -> int:
    from mmtrack.course.build import CourseError, build_course

    try:
        build_course(args.source, args.out, args.seed, args.force, args.course)
    except (CourseError, FileExistsError) as e:
        raise UserError(str(e)) from None
    print(f"{args.out}: student/ (hand out), instructor/ (solutions, notes), autograder-NAME.zip (Gradescope, one "
          "per assignment)")
    return 0


def _cmd_course_sync(args: argparse.Namespace) -> int:
    from mmtrack.course.course_file import CourseFileError, load_course
    from mmtrack.course.terms import SyncError, sync_notebooks

    folder = args.source / "notebooks"
    if not folder.is_dir():
        raise UserError(f"--source: {folder}: no such directory")
    try:
        changed = sync_notebooks(load_course(args.course or args.source / "course" / "course.yaml"), folder,
                                 args.check)
    except (CourseFileError, SyncError) as e:
        raise UserError(str(e)) from None
    verb = "out of date with the course file" if args.check else "rewritten"
    for path in changed:
        print(f"{path}: {verb}")
    return 1 if args.check and changed else 0


def _cmd_course_written(args: argparse.Namespace) -> int:
    from mmtrack.core.atomic import check_free
    from mmtrack.course.course_file import CourseFileError, default_course, load_course
    from mmtrack.course.submission import student_id
    from mmtrack.course.written import collect_student, write_written

    _check_submissions(args.submissions, (".ipynb",))
    ids = [student_id(path) for path in args.submissions]
    for sid in ids:
        if ids.count(sid) > 1 or sid == "index":
            raise UserError(f"SUBMISSION: two submissions are student {sid!r}" if sid != "index" else
                            "SUBMISSION: 'index' cannot be a student (its page would be the index)")
    try:
        check_free(args.out, args.force)
        course = default_course() if args.course is None else load_course(args.course)
        assignment = None if args.assignment is None else course.assignment(args.assignment)
    except (CourseFileError, FileExistsError) as e:
        raise UserError(str(e)) from None
    students = [collect_student(path, sid, assignment, course) for path, sid in zip(args.submissions, ids)]
    write_written(students, args.out, args.force)
    for s in students:
        missing = s.missing + list(s.notes)
        print(f"{s.student}: {len(s.answers) - len(s.missing)} of {len(s.answers)} answered"
              + (f"; missing: {', '.join(missing)}" if missing else ""))
    print(f"{args.out}: one page per student (STUDENT.html) and index.html")
    return 1 if any(s.missing or s.notes for s in students) else 0


class _Parser(argparse.ArgumentParser):
    """Bad arguments are one line `mmtrack: error: <field>: <reason>`, like every user error."""

    def error(self, message: str) -> NoReturn:
        raise UserError(message.removeprefix("argument "))

def _cmd_sweep(args: argparse.Namespace) -> int:
    from mmtrack.app.run import EXIT_INTERRUPTED
    from mmtrack.studies.sweep import FINISHED, STATUSES, run_sweep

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


# `mmtrack.studies.worlds` names its arguments as the function does; the user typed these options.
_WORLD_OPTIONS = {"seed": "--seed", "n_robots": "--n-robots", "passages": "--passages", "task_kind": "--task",
                  "margin": "--margin"}


def _cmd_world(args: argparse.Namespace) -> int:
    from mmtrack.studies.worlds import build_world, write_world

    try:
        margin = {} if args.margin is None else {"margin": args.margin}
        world = build_world(args.seed, args.n_robots, args.passages, args.task, **margin)
        write_world(world, args.out, args.force)
    except ScenarioError as e:
        raise UserError(f"{_WORLD_OPTIONS.get(e.field, e.field)}: {e.reason}") from None
    except OSError as e:  # ours name the option; the system's (no permission, a file in the way) do not
        raise UserError(str(e) if e.errno is None else f"--out: cannot write {args.out}: {e.strerror}") from None
    s = world.scenario
    print(f"{args.out}: {s['name']}, {len(s['obstacles'])} obstacles, horizon {s['task']['horizon']} s")
    return 0


def _copy_shipped(package: str, pattern: str, out: Path, force: bool) -> list[str]:
    """Copy the files of an installed package matching `pattern` into the new folder `out` (atomically)."""
    from importlib import resources

    from mmtrack.core.atomic import atomic_dir

    files = sorted((f for f in resources.files(package).iterdir() if Path(f.name).match(pattern)),
                   key=lambda f: f.name)
    try:
        with atomic_dir(out, "replace" if force else "error") as tmp:
            for f in files:
                (tmp / f.name).write_bytes(f.read_bytes())
    except FileExistsError as e:
        raise UserError(str(e)) from None
    except OSError as e:
        raise UserError(f"--out: cannot write {out}: {e.strerror}") from None
    return [f.name for f in files]


def _cmd_upgrade(args: argparse.Namespace) -> int:
    from mmtrack.config.formats import FORMAT
    from mmtrack.config.scenario import upgrade_file

    changes = upgrade_file(args.file, args.out)
    target = args.out or args.file
    if not changes:
        done = f", copied to {target}" if args.out else ", nothing to change"
        print(f"{args.file}: already format {FORMAT}{done}")
        return 0
    for line in changes:
        print(f"  {line}")
    print(f"{target}: format {FORMAT} ({len(changes)} change{'s' if len(changes) != 1 else ''})")
    return 0


def _cmd_examples(args: argparse.Namespace) -> int:
    names = _copy_shipped("mmtrack.data", "*.yaml", args.out, args.force)
    print(f"{args.out}: {', '.join(names)} (run one with `mmtrack run {args.out / names[0]} --out DIR`)")
    return 0


def _cmd_notebooks(args: argparse.Namespace) -> int:
    names = _copy_shipped("mmtrack.notebooks", "*.ipynb", args.out, args.force)
    print(f"{args.out}: {len(names)} notebooks, {names[0]} to {names[-1]} "
          f"(open them with `jupyter lab --ip=127.0.0.1 --notebook-dir={args.out}`)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mmtrack", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_check, _add_plan, _add_run, _add_grade, _add_course, _add_sweep, _add_world, _add_upgrade,
                _add_shipped_copies):
        add(sub)
    return parser


def _add_check(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="validate a scenario (a file, or a shipped one by name) and its world")
    p.add_argument("scenario", type=Path)
    p.set_defaults(func=_cmd_check)


def _add_planning_command(sub: argparse._SubParsersAction, name: str, help: str) -> argparse.ArgumentParser:
    """A command on a scenario that writes an output directory (`plan`, `run`)."""
    p = sub.add_parser(name, help=help)
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    return p


def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = _add_planning_command(sub, "plan", "plan the object's trajectory (MAPS^2, smoothing) and the footprints")
    p.set_defaults(func=_cmd_plan)


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = _add_planning_command(sub, "run", "plan, simulate the closed loop in Drake, judge and plot (the main job)")
    p.add_argument("--until", type=float, default=None, help="stop the simulation at this time (s)")
    p.add_argument("--no-meshcat", action="store_true", help="no Meshcat server and no recording.html")
    p.add_argument("--workers", type=int, default=1, choices=(0, 1),
                   help="1: solve the IK ahead in a second process (default); 0: in this process")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)


def _add_grade(sub: argparse._SubParsersAction) -> None:
    from mmtrack.course.feedback import FORMATS

    p = sub.add_parser("grade", help="grade exercise submissions, each in a process of its own",
                       description="Grade submissions: notebooks (their cells tagged `exercise`), .py files, or "
                                   "directories of them (one student each). Exit 1 when not every exercise graded "
                                   "passed.")
    p.add_argument("submissions", nargs="+", type=Path, metavar="SUBMISSION")
    p.add_argument("--seed", type=int, default=None,
                   help="base seed of the hidden variants: each student's checks get a seed derived from it and "
                        "their id (default: seed 0 for everyone, the notebooks' own checks)")
    p.add_argument("--format", choices=FORMATS, default="text",
                   help="text (default), csv, json or gradescope (results.json)")
    p.add_argument("--timeout", type=float, default=None,
                   help="wall-clock seconds per exercise of a file (default: the course file's, 60)")
    p.add_argument("--memory", type=int, default=None,
                   help="memory limit per exercise of a file, MB (default: the course file's, 2048)")
    p.add_argument("--student", default=None,
                   help="the student's id (default: the file's stem or the directory's name)")
    p.add_argument("--hidden", type=Path, default=None, metavar="DIR",
                   help="the hidden cases (the repository's course/hidden, the bundle's hidden): graded as well")
    p.add_argument("--course", type=Path, default=None, metavar="FILE",
                   help="the course file: exercises, points, limits (default: the installed course/course.yaml)")
    p.add_argument("--assignment", default=None, metavar="NAME",
                   help="grade exactly this assignment's exercises, naming the ones a submission lacks")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="grade N submissions at a time (default 1), each exercise still in a process of its own")
    p.set_defaults(func=_cmd_grade)


def _add_course(sub: argparse._SubParsersAction) -> None:
    course = sub.add_parser("course", help="build a course's hand-outs, sync its notebooks, collect written answers")
    course = course.add_subparsers(dest="course_command", required=True)
    p = course.add_parser("build",
                          help="student notebooks, the instructor's solutions and notes, a Gradescope autograder")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--source", type=Path, default=Path("."),
                   help="the course repository (default: the current directory)")
    p.add_argument("--seed", type=int, default=None, help="base seed of the per-student hidden variants on Gradescope")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument("--course", type=Path, default=None, metavar="FILE",
                   help="the course file: one bundle per assignment (default: SOURCE/course/course.yaml)")
    p.set_defaults(func=_cmd_course_build)
    p = course.add_parser("sync-notebooks",
                          help="write the course file's grading terms into the notebooks' exercise and question cells")
    p.add_argument("--source", type=Path, default=Path("."),
                   help="the course repository, whose notebooks/ are rewritten (default: the current directory)")
    p.add_argument("--course", type=Path, default=None, metavar="FILE",
                   help="the course file (default: SOURCE/course/course.yaml)")
    p.add_argument("--check", action="store_true",
                   help="rewrite nothing; exit 1 and name the notebooks whose terms differ from the course file")
    p.set_defaults(func=_cmd_course_sync)
    p = course.add_parser("collect-written", help="the written answers of each student, one HTML page each",
                          description="Each SUBMISSION is one student: a notebook or a directory of them (its name "
                                      "is the student's id, a file's is its stem). Exit 1 when an answer is missing.")
    p.add_argument("submissions", nargs="+", type=Path, metavar="SUBMISSION")
    p.add_argument("--out", type=Path, required=True, help="output directory: STUDENT.html per student, index.html")
    p.add_argument("--force", action="store_true", help="overwrite an existing output directory")
    p.add_argument("--course", type=Path, default=None, metavar="FILE",
                   help="the course file: the written questions' points (default: the installed course/course.yaml)")
    p.add_argument("--assignment", default=None, metavar="NAME",
                   help="a question of this assignment that a submission lacks is reported missing")
    p.set_defaults(func=_cmd_course_written)


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run the scenario over a grid of parameter values (Dask), into one table")
    p.add_argument("scenario", type=Path)
    p.add_argument("--grid", type=Path, required=True, help="grid file: product and/or cells of scenario paths")
    p.add_argument("--out", type=Path, required=True, help="sweep folder (a rerun resumes it)")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers, one cell each (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://HOST:8786) whose workers run the cells")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


def _add_world(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("world", help="generate a scenario: K barriers with one passage each and a task from a template")
    p.add_argument("--seed", type=int, required=True, help="the world's seed (same seed, same file)")
    p.add_argument("--n-robots", type=int, required=True,
                   help="team size: 2 to 6 (5 and 6 carry a 1.8 m beam in two rows)")
    p.add_argument("--passages", type=int, required=True, help="number of barriers, one passage each (1 to 6)")
    p.add_argument("--task", default="sequence",
                   help="task template: sequence (default), eventually, until, either, patrol or mixed")
    p.add_argument("--margin", type=float, metavar="M",
                   help="passages at the edge: each M (a fraction, 0 to 1) above the narrowest width that leaves a "
                   "base centre 0.7 m, for 5 and 6 robots the rows' width abreast (default: drawn in 1.4-1.8 m and "
                   "widened to that)")
    p.add_argument("--out", type=Path, required=True, help="scenario file to write (YAML)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=_cmd_world)


def _add_upgrade(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("upgrade", help="rewrite a scenario file of an older format in the current one (comments kept)")
    p.add_argument("file", type=Path, help="the scenario file (rewritten in place unless --out)")
    p.add_argument("--out", type=Path, default=None, help="write the upgraded file here instead")
    p.set_defaults(func=_cmd_upgrade)


def _add_shipped_copies(sub: argparse._SubParsersAction) -> None:
    """`examples` and `notebooks`: copy shipped files into a new folder."""
    for name, func, what in (("examples", _cmd_examples, "the shipped scenario files, to copy and edit"),
                             ("notebooks", _cmd_notebooks, "the course notebooks 00-07, to run and edit")):
        p = sub.add_parser(name, help=f"write {what} into a new folder")
        p.add_argument("--out", type=Path, required=True, help="folder to create")
        p.add_argument("--force", action="store_true", help="replace an existing folder")
        p.set_defaults(func=func)


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except (ScenarioError, UserError) as e:
        print(f"mmtrack: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
