"""`mmtrack run`: the paper's whole pipeline on one scenario, judged, plotted and recorded.

Offline: MAPS^2 + smoothing (object trajectory), footprint planner (base trajectories).
Online: the closed loop (`mmtrack.sim.closed_loop`). Results go to DIR, written into a temporary
folder beside it and renamed into place at the end, so DIR never holds a half-written result.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import matplotlib.pyplot as plt
import numpy as np

from mmtrack.config.scenario import Scenario
from mmtrack.core.atomic import atomic_dir, check_free
from mmtrack.evaluation import figures, judge
from mmtrack.evaluation.figures import fig_footprints, fig_postprocessing
from mmtrack.planning.plan import OfflinePlan, plan_offline, write_plan_files
from mmtrack.planning.references import PlanSamples
from mmtrack.sim.closed_loop import Fault, simulate_closed_loop

EXIT_OK, EXIT_FAILED, EXIT_INTERRUPTED = 0, 1, 130


@dataclass
class PlanFigures:
    """The offline plan's keys of summary.json (the first ones; s, m, robustness in m)."""

    scenario: str
    seed: int
    stl_robustness_plan: float
    maps2_time_s: float
    maps2_iterations: int
    footprint_time_s: float
    min_superellipse_margin: float
    min_base_distance_m: float
    max_base_step_m: float
    max_base_grasp_distance_m: float
    min_base_object_distance_m: float
    min_base_path_clearance_m: float
    replans: list[dict]

    @classmethod
    def of(cls, scenario: Scenario, plan: OfflinePlan) -> PlanFigures:
        obj, fp = plan.object, plan.footprint.report
        return cls(scenario.name, obj.seed, obj.robustness.value, obj.maps2.time_s, obj.maps2.iterations,
                   fp.total_time_s, fp.min_superellipse_margin, fp.min_base_distance_m, fp.max_base_step_m,
                   fp.max_grasp_distance_m, fp.min_object_distance_m, fp.min_true_clearance_m, list(plan.replans))


@dataclass
class RunSummary:
    """summary.json: the plan's figures, the judged execution, the verdict, and the perturbations the
    run was given and got (`mmtrack.sim.perturbations.Perturbations.report`)."""

    plan: PlanFigures
    execution: judge.Execution
    success: bool
    failure_reasons: list[str]
    judge_time_s: float
    perturbations: dict

    def as_dict(self) -> dict:
        """The flat mapping written to summary.json."""
        return (dataclasses.asdict(self.plan) | self.execution.as_dict()
                | {"success": self.success, "failure_reasons": self.failure_reasons, "judge_time_s": self.judge_time_s,
                   "perturbations": self.perturbations})


@dataclass
class RunOutcome:
    exit_code: int
    summary: RunSummary


def _save(fig: plt.Figure, path: Path) -> None:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_run_outputs(folder: Path, scenario: Scenario, result, report: judge.RunReport,
                      summary: RunSummary, recording_html: str | None) -> None:
    """summary.json, log.csv, figures/*.png and recording.html into `folder`."""
    fig_dir = folder / "figures"
    fig_dir.mkdir(exist_ok=True)
    report.log.to_csv(folder / "log.csv", index=False)
    report.actuation.frame().to_csv(folder / "actuation.csv", index=False)
    _save(figures.fig_collision_cost(report.log), fig_dir / "collision_cost.png")
    _save(figures.fig_object_error(report.log), fig_dir / "object_position_error.png")
    _save(figures.fig_object_tracking(report.log), fig_dir / "object_trajectory_tracking.png")
    _save(figures.fig_base_tracking(report.log, result.team.n), fig_dir / "base_footprint_tracking.png")
    if "base0_lateral_speed_m_s" in report.log:
        _save(figures.fig_lateral_slip(report.log, result.team.n), fig_dir / "lateral_slip.png")
    nq = result.team.plant.num_positions()
    crossings = report.execution.passages
    times = [c["time_s"] for c in crossings] or figures.passage_times(scenario, report.log)
    titles = [f"t = {c['time_s']:.1f} s, {c['between']}\n"
              f"nearest {100 * c['min_distance_m']:.1f} cm ({c['nearest_pair']})"
              for c in crossings] or None
    if times:
        _save(figures.fig_snapshots(scenario, result.team, result.t, result.x[:, :nq], times, titles),
              fig_dir / "snapshots.png")
    if recording_html is not None:
        (folder / "recording.html").write_text(recording_html)
    (folder / "summary.json").write_text(json.dumps(summary.as_dict(), indent=2, default=_json_default))


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)


def progress_bar(total: float, disable: bool = False, stream: TextIO | None = None):
    """Progress over simulated seconds with the real-time factor and the last IK solve time: a tqdm
    bar on a terminal, a progress widget in a notebook (given no `stream`); on anything else (a log
    file, a pipe) one plain line every 10 % instead of the bar's carriage-return frames. Returns
    (closable, update(t_sim, wall_s, last_step))."""
    from tqdm import tqdm
    from tqdm.notebook import tqdm as tqdm_notebook

    notebook = stream is None and "ipykernel" in sys.modules
    stream = sys.stderr if stream is None else stream
    interactive = notebook or stream.isatty()
    bar = (tqdm_notebook if notebook else tqdm)(
        total=round(total, 1), unit="sim s", disable=disable or not interactive, dynamic_ncols=True, mininterval=0.5,
        file=stream, bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}{postfix}]")
    next_line = [0.1 * total]

    def update(t_sim: float, wall_s: float, step) -> None:
        ms = 0.0 if step.record is None else 1000.0 * step.record.wall_time
        rtf = t_sim / max(wall_s, 1e-9)
        if interactive:
            bar.n = round(t_sim, 1)
            bar.set_postfix_str(f"RTF {rtf:.2f}, IK {ms:.0f} ms", refresh=False)
            bar.refresh()
        elif not disable and t_sim >= next_line[0] - 1e-9:
            print(f"simulated {t_sim:.1f}/{total:.1f} s ({100 * t_sim / total:.0f} %), RTF {rtf:.2f}, IK {ms:.0f} ms, "
                  f"{wall_s:.0f} s elapsed", file=stream, flush=True)
            next_line[0] += 0.1 * total

    return bar, update


def simulate_and_judge(scenario: Scenario, plan: PlanSamples, folder: Path, plan_figures: PlanFigures,
                       until: float | None, meshcat, workers: int, show_progress: bool,
                       faults: tuple[Fault, ...] = ()) -> RunOutcome:
    """Run the closed loop on `plan`, judge it and write every output into `folder`; `faults`: those
    survived before the simulation (summary.json lists them first)."""
    T = scenario.task.horizon if until is None else min(until, scenario.task.horizon)
    bar, update = progress_bar(T, disable=not show_progress)
    t0 = time.perf_counter()
    try:
        result = simulate_closed_loop(scenario, plan, until=until, meshcat=meshcat, workers=workers, progress=update)
    finally:
        bar.close()
    report = judge.judge(scenario, plan, result, faults=faults)
    ok, why = judge.is_success(report.execution)
    summary = RunSummary(plan_figures, report.execution, ok, why,
                         round(time.perf_counter() - t0 - result.wall_time_s, 3), result.perturbation_report())
    html = meshcat.StaticHtml() if meshcat is not None else None
    write_run_outputs(folder, scenario, result, report, summary, html)
    code = EXIT_INTERRUPTED if result.interrupted else (EXIT_OK if ok else EXIT_FAILED)
    return RunOutcome(code, summary)


def run_job(scenario: Scenario, out_dir: Path, force: bool = False, seed: int | None = None,
            until: float | None = None, use_meshcat: bool = True, workers: int = 1,
            show_progress: bool = True, plan: OfflinePlan | None = None) -> RunOutcome:
    """The main job: plan offline (unless given the scenario's `plan`), simulate the closed loop,
    judge, and write DIR atomically: the plan's files, summary.json, log.csv, figures/ and
    recording.html (with Meshcat)."""
    check_free(out_dir, force)
    if plan is None:
        plan = plan_offline(scenario, seed)
    meshcat, faults = open_meshcat(show_progress) if use_meshcat else (None, ())
    with atomic_dir(out_dir, "replace" if force else "error") as tmp:
        write_plan_files(plan, tmp)
        write_plan_figures(scenario, plan, tmp / "figures")
        outcome = simulate_and_judge(scenario, plan.samples(), tmp, PlanFigures.of(scenario, plan), until, meshcat,
                                     workers, show_progress, faults)
    return outcome


def open_meshcat(show_progress: bool = True):
    """(Meshcat, ()) for the run's recording, or (None, (its fault,)) with a one-line warning on
    stderr when the server cannot start (e.g. its port is taken): the run goes on as --no-meshcat."""
    from mmtrack.sim.visualization import start_meshcat

    try:
        meshcat = start_meshcat()
    except RuntimeError as e:
        fault = Fault("meshcat_unavailable", f"Meshcat could not start ({e})", None,
                      "ran without Meshcat, as --no-meshcat: no recording.html")
        print(f"mmtrack: warning: {fault}", file=sys.stderr)
        return None, (fault,)
    if show_progress:
        print(f"Meshcat: {meshcat.web_url()}")
    return meshcat, ()


def write_plan_figures(scenario: Scenario, plan: OfflinePlan, fig_dir: Path) -> None:
    """The offline figures: MAPS^2 post-processing and the footprints with super-ellipses."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    m = plan.object.maps2
    _save(fig_postprocessing(m.times, m.positions, plan.object.smoothed, scenario.task.max_object_speed),
          fig_dir / "maps2_postprocessing.png")
    _save(fig_footprints(scenario, plan.footprint, plan.samples(1.0).p_WO), fig_dir / "footprints.png")
