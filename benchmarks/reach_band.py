"""The footprint planner's reach band, measured on each robot's arm (`mmtrack.model.reach`).

For each robot of the scenario: a map of base positions on a grid in its grasp frame (x along its
outward bearing, y to its left, origin at its grasp point; the object centre at x = -grasp_radius)
from which the arm holds its grasp with the margins of `mmtrack.model.reach` ('#'), or not ('.');
positions inside the robot's band (`mmtrack.model.arms.reach_bands`: the tighter of `footprint.reach_max` /
`reach_object_distance` and its arm model's) are upper case
('H' holds, 'X' does not: a hole in the band). Then the band's boundary, point by point. The band
passes when no 'X' and no boundary point fails.

`--along-plan` instead runs the online IK alone along the scenario's offline plan (every update
warm-started from the previous target, `mmtrack.online.ik.run_references`): flagged updates, how far the
bases go from their plan (per axis, the paper's band b_ref +- nu, and Euclidean), the share of
updates with every base within nu, and where the bases end up relative to their grasp points.

Run: `.venv/bin/python benchmarks/reach_band.py [SCENARIO] [--spacing M] [--along-plan]` (about a
minute per robot; the IK along the paper's plan two to four minutes).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from mmtrack.config.scenario import Scenario, load_scenario
from mmtrack.model.arms import reach_bands
from mmtrack.model.formation import R_WO_yaw, grasp_points_O
from mmtrack.model.reach import band_boundary, in_band, reach_map, reach_models
from mmtrack.online.ik import OnlineIK, run_references
from mmtrack.planning.plan import plan_offline

DATA = Path(__file__).resolve().parent.parent / "data"


def along_plan(s: Scenario) -> None:
    """The online IK alone along the offline plan; prints what it did with the bases."""
    plan = plan_offline(s)
    refs = plan.samples(1.0 / s.ik.rate_hz)
    ik = OnlineIK(s)
    t0 = time.perf_counter()
    records = run_references(ik, refs)
    b = np.array([r.q_des[ik.layout.base_xy] for r in records])
    p = np.array([r.p_WO for r in records])
    axis, euclid = np.abs(b - refs.b).max(axis=-1), np.linalg.norm(b - refs.b, axis=-1)
    nu = s.ik.base_tolerance
    g = p[:, None, :2] + grasp_points_O(s)[:, :2] @ R_WO_yaw(np.radians(s.object.yaw_deg)).T
    print(f"{s.name}: IK along the plan, base_hold {s.ik.base_hold} m, nu {nu} m, {len(records)} updates "
          f"({time.perf_counter() - t0:.0f} s), {len(plan.replans)} re-plans of the object")
    print(f"  flagged updates: {sum(not r.success for r in records)}")
    print(f"  bases from their plan: per axis <= {axis.max():.3f} m, Euclidean <= {euclid.max():.3f} m")
    print(f"  share of updates with every base within nu: per axis "
          f"{np.mean((axis <= nu + 1e-9).all(axis=1)):.3f}, "
          f"Euclidean {np.mean((euclid <= nu).all(axis=1)):.3f}")
    print(f"  bases to their grasp points {np.linalg.norm(b - g, axis=-1).min():.2f}-"
          f"{np.linalg.norm(b - g, axis=-1).max():.2f} m, "
          f"to the object centre >= {np.linalg.norm(b - p[:, None, :2], axis=-1).min():.2f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(DATA / "paper.yaml"))
    ap.add_argument("--spacing", type=float, default=0.05, help="grid spacing (m)")
    ap.add_argument("--along-plan", action="store_true", help="the online IK along the offline plan instead")
    args = ap.parse_args()
    s = load_scenario(args.scenario)
    if args.along_plan:
        along_plan(s)
        return
    models = reach_models(s)
    model = models[0]
    reach_max, object_distance = reach_bands(s)
    print(f"{s.name}: bands reach_max {reach_max.tolist()} m, reach_object_distance {object_distance.tolist()} m; "
          f"margins: joints "
          f"{model.joint_margin} rad, links to object {model.clearance} m, sigma_min {model.sigma_min}")
    failures = 0
    for i in range(s.team.n_robots):
        t0 = time.perf_counter()
        model = models[i]
        xs, ys, holds = reach_map(model, i, args.spacing)
        u, g = model.outward(i), model.grasp_point(i)
        v = np.array([-u[1], u[0]])
        print(f"\nrobot {i}, {model.arm.name} (x -> outward, rows y from {ys[-1]:+.2f} down to {ys[0]:+.2f} m, "
              f"columns x from {xs[0]:+.2f} m):")
        for r in range(len(ys) - 1, -1, -1):
            row = ""
            for c, x in enumerate(xs):
                if np.hypot(x, ys[r]) > xs[-1]:
                    row += " "
                    continue
                inside = in_band(s, model, i, g + x * u + ys[r] * v)
                row += ("H" if holds[r, c] else "X") if inside else ("#" if holds[r, c] else ".")
                failures += inside and not holds[r, c]
            print(f"  {ys[r]:+.2f} {row}")
        boundary = band_boundary(s, model, i)
        bad = [b for b in boundary if not model.hold(i, b).ok]
        failures += len(bad)
        print(f"  boundary: {len(boundary) - len(bad)} of {len(boundary)} points hold"
              + (f"; failing at {np.round(bad, 3).tolist()}" if bad else "") + f"  ({time.perf_counter() - t0:.0f} s)")
    print("\nthe band " + ("passes" if failures == 0 else f"FAILS at {failures} points"))


if __name__ == "__main__":
    main()
