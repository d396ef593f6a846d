"""Robustness margins: how large a perturbation the team's closed loop takes before it fails.

A study is a base scenario, a list of perturbation axes and a list of seeds (`perturbations.seed`).
An axis sets one kind of the scenario's `perturbations` (mmtrack.sim.perturbations) to a magnitude m:
each of its paths gets m times a factor (a number) or m times a direction (a list: a force's vector),
beside fixed settings (e.g. the disturbance's `kind`). Every (axis, magnitude, seed) is one cell of an
`mmtrack sweep` (mmtrack.studies.sweep.run_sweep: a full `mmtrack run` each, scheduled with Dask); an
axis's nominal magnitude (0, or 1 for a scale factor) perturbs nothing, so every axis shares one
unperturbed cell, run once (with every perturbation off the seed seeds nothing).

The sweep's table is reduced per axis and magnitude (`level_table`): the runs, the share that
succeeded (`mmtrack run`'s exit 0: the task met, or on a run shorter than its horizon not violated
yet, with no collision or contact; errors and timeouts count as failures), the executed STL
robustness (min and median over the runs whose span decides it) and the least obstacle distance
(m); and per axis (`margin_table`) the margin: the largest magnitude at which every seed succeeds,
and every smaller one too, with the first magnitude at which one does not and why.
"""
from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd

from mmtrack.studies.sweep import DEFAULT_TIMEOUT_S, cell_name, run_sweep

SEED_PATH = "perturbations.seed"
LEVEL_COLUMNS = ("axis", "unit", "magnitude", "runs", "succeeded", "success_rate", "robustness_min",
                 "robustness_median", "min_obstacle_distance_m")
MARGIN_COLUMNS = ("axis", "unit", "margin", "first_failure", "why")


@dataclass(frozen=True)
class Axis:
    """One perturbation's magnitude m: `paths` maps a scenario path to a factor (its value m * factor)
    or a direction (its value [m * d for d in direction]); `fixed` is set at every magnitude;
    `nominal` is the magnitude that perturbs nothing; `seeded`: the perturbation is random (a run per
    seed), else one run (the first seed) stands for all."""

    name: str
    unit: str
    magnitudes: tuple[float, ...]
    paths: Mapping[str, float | tuple[float, ...]]
    fixed: Mapping[str, Any] = field(default_factory=dict)
    nominal: float = 0.0
    seeded: bool = True

    def params(self, magnitude: float) -> dict[str, Any]:
        """The scenario paths and values of this axis at `magnitude`."""
        scaled = {p: [magnitude * d for d in f] if isinstance(f, (tuple, list)) else magnitude * f
                  for p, f in self.paths.items()}
        return {**self.fixed, **scaled}


_DISTURBANCE = {"perturbations.input_disturbance.kind": "band_limited"}
_PUSH = {"perturbations.object_push.start_s": 5.0, "perturbations.object_push.duration_s": 0.5}

# The axes of benchmarks/robustness.py and docs/results.md: their magnitudes reach failures on the
# paper's world and the generated ones.
AXES = (
    Axis("arm joint disturbance", "N·m", (20.0, 50.0, 100.0),
         {"perturbations.input_disturbance.joints": 1.0}, _DISTURBANCE),
    Axis("base disturbance", "N", (1000.0, 2500.0, 5000.0),
         {"perturbations.input_disturbance.base_xy": 1.0, "perturbations.input_disturbance.base_yaw": 0.1},
         _DISTURBANCE),
    Axis("object push (0.5 s, +y)", "N", (800.0, 2000.0, 5000.0),
         {"perturbations.object_push.force": (0.0, 1.0, 0.0)}, _PUSH, seeded=False),
    Axis("object force (+y)", "N", (100.0, 300.0, 1000.0), {"perturbations.object_force.force": (0.0, 1.0, 0.0)},
         seeded=False),
    Axis("measurement noise std", "rad, m", (0.03, 0.1, 0.3),
         {"perturbations.measurement.position_std": 1.0, "perturbations.measurement.velocity_std": 10.0}),
    Axis("object mass scale", "×", (4.0, 16.0, 32.0), {"perturbations.model_error.object_mass_scale": 1.0},
         nominal=1.0, seeded=False),
    Axis("IK latency", "ms", (300.0, 1000.0, 3000.0), {"perturbations.timing.ik_latency_ms": 1.0}, seeded=False),
    Axis("IK drop probability", "", (0.5, 0.8, 0.95), {"perturbations.timing.ik_drop_probability": 1.0}),
)


def robustness_cells(axes: Sequence[Axis], seeds: Sequence[int]) -> list[tuple[dict[str, Any], str | None, float]]:
    """(params, axis name, magnitude) of every cell: the unperturbed one (axis None), then each axis's
    magnitudes other than its nominal one, each seed (the first only, for an axis not seeded)."""
    cells: list[tuple[dict[str, Any], str | None, float]] = [({SEED_PATH: int(seeds[0])}, None, 0.0)]
    for axis in axes:
        for m in axis.magnitudes:
            if m != axis.nominal:
                cells += [({**axis.params(m), SEED_PATH: int(s)}, axis.name, float(m))
                          for s in (seeds if axis.seeded else seeds[:1])]
    return cells


def robustness_grid(axes: Sequence[Axis], seeds: Sequence[int], until: float | None = None,
                    timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """The `mmtrack sweep` grid (a mapping) of the study: explicit cells, each run until `until` s
    (None: the task's horizon)."""
    if not seeds:
        raise ValueError("seeds: give at least one perturbations.seed")
    run = {} if until is None else {"until": float(until)}
    return {"run": run, "timeout_s": timeout_s, "cells": [p for p, _, _ in robustness_cells(axes, seeds)]}


def run_robustness(scenario: str | Path, out_dir: str | Path, axes: Sequence[Axis] = AXES,
                   seeds: Sequence[int] = (0, 1), until: float | None = None, workers: int | None = None,
                   scheduler: str | None = None, progress: bool = True) -> pd.DataFrame:
    """Sweep the study on the scenario file into `out_dir` (mmtrack.studies.sweep's folder, resumable)
    and return the sweep's table with each row's `axis` and `magnitude` (the unperturbed cell's
    axis is empty)."""
    labels = {cell_name(p): (a, m) for p, a, m in robustness_cells(axes, seeds)}
    table = run_sweep(scenario, robustness_grid(axes, seeds, until), out_dir, workers, scheduler, progress)
    table.insert(1, "axis", [labels[c][0] for c in table["cell"]])
    table.insert(2, "magnitude", [labels[c][1] for c in table["cell"]])
    return table


def level_table(results: pd.DataFrame, axes: Sequence[Axis]) -> pd.DataFrame:
    """Per axis and magnitude (the nominal one: the unperturbed cell): runs, succeeded, success_rate,
    robustness_min / _median (executed; NaN where no run's span decides it), min_obstacle_distance_m."""
    baseline = results[results["axis"].isna()]
    rows = []
    for axis in axes:
        cells = results[results["axis"] == axis.name]
        levels = [(axis.nominal, baseline)]
        levels += [(m, cells[cells["magnitude"] == m]) for m in axis.magnitudes if m != axis.nominal]
        for m, group in levels:
            rows.append({"axis": axis.name, "unit": axis.unit, "magnitude": m, **_outcomes(group)})
    return pd.DataFrame(rows, columns=list(LEVEL_COLUMNS))


def _outcomes(group: pd.DataFrame) -> dict[str, Any]:
    ok = group["status"].eq("ok")
    rho = pd.to_numeric(group.get("stl_robustness_executed", pd.Series(dtype=float)), errors="coerce").dropna()
    distance = pd.to_numeric(group.get("min_obstacle_distance_m", pd.Series(dtype=float)), errors="coerce")
    return {"runs": len(group), "succeeded": int(ok.sum()), "success_rate": float(ok.mean()) if len(group) else None,
            "robustness_min": rho.min() if len(rho) else float("nan"),
            "robustness_median": rho.median() if len(rho) else float("nan"),
            "min_obstacle_distance_m": distance.min()}


def margin_table(results: pd.DataFrame, axes: Sequence[Axis]) -> pd.DataFrame:
    """Per axis: `margin`, the largest magnitude at which every run succeeds and at every smaller one
    (NaN: not even the nominal one), `first_failure`, the next magnitude (NaN: none failed, the margin
    is only a lower bound), and `why`, a failing run's first reason there."""
    levels = level_table(results, axes)
    rows = []
    for axis in axes:
        ordered = levels[levels["axis"] == axis.name].sort_values("magnitude")
        failing = ordered[ordered["succeeded"] < ordered["runs"]]
        first = failing["magnitude"].iloc[0] if len(failing) else float("nan")
        below = ordered["magnitude"] < first if len(failing) else ordered["magnitude"].notna()
        margin = ordered.loc[below, "magnitude"].max() if below.any() else float("nan")
        rows.append({"axis": axis.name, "unit": axis.unit, "margin": margin, "first_failure": first,
                     "why": _why(results, axis, first) if len(failing) else ""})
    return pd.DataFrame(rows, columns=list(MARGIN_COLUMNS))


def _why(results: pd.DataFrame, axis: Axis, magnitude: float) -> str:
    """The first failure reason of the first failing run of `axis` at `magnitude`."""
    cells = results[results["axis"].isna()] if magnitude == axis.nominal else \
        results[(results["axis"] == axis.name) & (results["magnitude"] == magnitude)]
    for _, row in cells[~cells["status"].eq("ok")].iterrows():
        reasons = json.loads(row["failure_reasons"]) if isinstance(row.get("failure_reasons"), str) else []
        return reasons[0] if reasons else f"{row['status']}: {row.get('error')}"
    return ""


def fig_levels(levels: pd.DataFrame, hue: str | None = None) -> plt.Figure:
    """Success rate, least executed robustness and least obstacle distance against each axis's
    magnitude, one column per axis; one line per value of the `hue` column (e.g. the world)."""
    axes = list(dict.fromkeys(levels["axis"]))
    quantities = (("success_rate", "success rate"), ("robustness_min", "executed robustness, min"),
                  ("min_obstacle_distance_m", "min obstacle distance (m)"))
    fig, grid = plt.subplots(len(quantities), len(axes), figsize=(2.6 * len(axes), 6.5), squeeze=False)
    groups = list(levels.groupby(hue, sort=False)) if hue else [(None, levels)]
    for j, name in enumerate(axes):
        for label, group in groups:
            cells = group[group["axis"] == name].sort_values("magnitude")
            for i, (column, _) in enumerate(quantities):
                grid[i, j].plot(range(len(cells)), cells[column], "o-", label=label)
                grid[i, j].set_xticks(range(len(cells)), [f"{m:g}" for m in cells["magnitude"]])
        unit = levels.loc[levels["axis"] == name, "unit"].iloc[0]
        grid[-1, j].set_xlabel(f"{name}" + (f" ({unit})" if unit else ""), fontsize="small")
    for i, (_, title) in enumerate(quantities):
        grid[i, 0].set_ylabel(title, fontsize="small")
        for ax in grid[i]:
            ax.axhline(0.0 if i else 1.0, color="tab:red", lw=0.8, ls="--")
            if not i:
                ax.set_ylim(-0.05, 1.1)
    if hue:
        grid[0, -1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    fig.tight_layout()
    return fig
