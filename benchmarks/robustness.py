"""Print the robustness margins (mmtrack.studies.robustness) of the paper's world and generated worlds:
success rate, executed robustness and least obstacle distance against each perturbation's magnitude,
and per perturbation the largest magnitude at which every seed succeeds.

    .venv/bin/python benchmarks/robustness.py [--worlds paper 11:3:1 ...] [--seeds 0 1] [--until T]
        [--paper-until T] [--axes NAME ...] [--workers 2] [--out runs/robustness]

A world is `paper`, `quick`, a scenario file, or SEED:N:K, the world of `mmtrack world --seed SEED
--n-robots N --passages K`. Each world is one `mmtrack sweep` in OUT/<world>/ (rerunning resumes it);
OUT/levels.csv, OUT/margins.csv and OUT/robustness.png gather them.
"""
from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from mmtrack.config.notebook import scenario_path
from mmtrack.config.scenario import ScenarioError
from mmtrack.studies.robustness import AXES, fig_levels, level_table, margin_table, run_robustness
from mmtrack.studies.worlds import build_world, write_world

WORLDS = ("paper", "11:3:1", "12:2:1")


def world_file(world: str, folder: Path) -> tuple[str, Path]:
    """(name, scenario file) of a world argument; a generated world is written into `folder`."""
    if match := re.fullmatch(r"(\d+):(\d+):(\d+)", world):
        seed, n, k = map(int, match.groups())
        path = folder / f"world_s{seed}_n{n}_k{k}.yaml"
        write_world(build_world(seed, n, k), path, force=True)
        return path.stem, path
    path = scenario_path(world)
    return path.stem, path


def _num(value: float, fmt: str = "g") -> str:
    return "–" if pd.isna(value) else format(value, fmt)


def markdown(margins: pd.DataFrame, levels: pd.DataFrame) -> str:
    """docs/results.md's two tables: the margin per axis and world (and the first failing magnitude),
    then per axis, magnitude and world: succeeded / runs, least executed robustness, least obstacle
    distance (mm)."""
    worlds = list(dict.fromkeys(levels["world"]))
    head = lambda first: [f"| {first} | " + " | ".join(f"`{w}`" for w in worlds) + " |",  # noqa: E731
                          "|---" * (len(worlds) + 1) + "|"]
    lines = head("perturbation: margin (first failure)")
    for (axis, unit), group in margins.groupby(["axis", "unit"], sort=False):
        rows = group.set_index("world").reindex(worlds).itertuples()
        cells = [f"{_num(r.margin)} ({_num(r.first_failure)})" for r in rows]
        lines.append(f"| {axis}" + (f", {unit}" if unit else "") + " | " + " | ".join(cells) + " |")
    lines += ["", *head("perturbation, magnitude: succeeded, ρ min, d min (mm)")]
    for (axis, magnitude), group in levels.groupby(["axis", "magnitude"], sort=False):
        rows = group.set_index("world").reindex(worlds).itertuples()
        cells = [f"{r.succeeded}/{r.runs}, " + _num(r.robustness_min, ".3f") + ", "
                 + _num(1000 * r.min_obstacle_distance_m, ".0f") for r in rows]
        lines.append(f"| {axis} {magnitude:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", default=list(WORLDS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1], help="perturbations.seed values")
    parser.add_argument("--until", type=float, default=None, help="simulate every world only up to T s")
    parser.add_argument("--paper-until", type=float, default=None, help="simulate the paper's world up to T s")
    parser.add_argument("--axes", nargs="+", choices=[a.name for a in AXES], default=None, metavar="NAME")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("runs/robustness"))
    args = parser.parse_args(argv)
    axes = [a for a in AXES if args.axes is None or a.name in args.axes]
    args.out.mkdir(parents=True, exist_ok=True)
    levels, margins, t0 = [], [], time.perf_counter()
    for world in args.worlds:
        name, path = world_file(world, args.out)
        until = args.paper_until if name == "paper" and args.paper_until is not None else args.until
        print(f"-- {name}: {path}, until {until or 'the horizon'} ({time.perf_counter() - t0:.0f} s)", flush=True)
        try:
            results = run_robustness(path, args.out / name, axes, args.seeds, until, workers=args.workers)
        except ScenarioError as e:
            print(f"robustness.py: error: {e}", file=sys.stderr)
            return 2
        levels.append(level_table(results, axes).assign(world=name))
        margins.append(margin_table(results, axes).assign(world=name))
    levels, margins = pd.concat(levels, ignore_index=True), pd.concat(margins, ignore_index=True)
    levels.to_csv(args.out / "levels.csv", index=False)
    margins.to_csv(args.out / "margins.csv", index=False)
    fig = fig_levels(levels, hue="world")
    fig.savefig(args.out / "robustness.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    pd.set_option("display.width", 250)
    pd.set_option("display.max_colwidth", 120)
    print(levels.to_string(index=False, float_format="{:.3g}".format))
    print(margins.to_string(index=False, float_format="{:.3g}".format))
    print(markdown(margins, levels))
    print(f"({time.perf_counter() - t0:.0f} s; {args.out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
