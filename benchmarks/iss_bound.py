"""Print the ISS study of the grasped team (mmtrack.evaluation.iss, issue 25): the ultimate bound of
(e, edot) per joint group against the disturbance bound w_bar, predicted by the team's linearisation and
measured in the station (3 s runs holding still), per disturbance kind; where the effort limits break the
linear argument; and save the figure.

    .venv/bin/python benchmarks/iss_bound.py [--scenario data/quick.yaml] [--figure docs/figures/iss_team.png]
"""
from __future__ import annotations

import argparse
import time

import matplotlib
import pandas as pd

from mmtrack.config.notebook import scenario_path
from mmtrack.config.scenario import load_scenario
from mmtrack.evaluation import iss

LEVELS = [0.5, 1, 2, 4, 8, 12, 13, 14, 15, 16, 20, 30, 40]
KINDS = ("constant", "sinusoidal", "band_limited")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(scenario_path("quick")))
    parser.add_argument("--levels", type=float, nargs="+", default=LEVELS, help="w_bar values (N m, N)")
    parser.add_argument("--figure", default="docs/figures/iss_team.png")
    args = parser.parse_args(argv)
    matplotlib.use("Agg")
    pd.set_option("display.width", 220)
    pd.set_option("display.max_columns", 20)
    pd.set_option("display.float_format", "{:.3g}".format)
    sc = load_scenario(args.scenario)
    t0 = time.perf_counter()
    studies = {}
    for kind in KINDS:
        studies[kind] = study = iss.iss_team_study(sc, args.levels, kind)
        print(f"== {kind}: ultimate bound over [1, 3] s (e in the unit; edot per s), "
              f"linear argument broken at {iss.linear_limits(study)}")
        print(study.drop(columns=["expected_edot"]).to_string(index=False))
        print()
    iss.plot_study(studies).savefig(args.figure, dpi=70)
    print(f"figure: {args.figure} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
