"""Footprint planner (problem eq_passage:opt): super-ellipse containment, constraint satisfaction
checked from the plan's arrays with code independent of mmtrack.planning.footprint, infeasible worlds, the
reach band (measured on the Panda) and footprint-aware re-planning of the object."""
import csv
import dataclasses
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.trajectories import PiecewisePolynomial

from mmtrack.config.scenario import ScenarioError, load_scenario, scenario_from_dict
from mmtrack.core.geometry import signed_distance_polygon
from mmtrack.model.formation import grasp_points_O, nominal_base_positions
from mmtrack.model.reach import ReachModel, band_boundary
from mmtrack.planning.footprint import (
    FootprintInfeasible,
    area_report,
    footprint_summary,
    plan_footprints,
    plan_on_knots,
    scenario_superellipses,
    write_base_trajectories_csv,
)
from mmtrack.planning.footprint.problem import build_problem
from mmtrack.planning.footprint.rows import pair_cost, step_rows
from mmtrack.planning.footprint.windows import split_run, window_steps
from mmtrack.planning.plan import plan_object, plan_offline
from mmtrack.studies.worlds import generate_world
from mmtrack.task.spec import task_formula

DATA = Path(__file__).resolve().parent.parent / "data"
SCENARIOS = sorted(DATA.glob("*.yaml"))

# Hand-made object routes (t s, (x, y) m) through the passages; t None: timed by arc length. The
# paper route passes the roundabout above, through the 1.6 m gap between it and wall_a.
ROUTES = {
    "paper": [(0, (-7.5, 6.5)), (None, (-5.0, 7.3)), (None, (-2.0, 7.3)), (37, (0, 8)), (38, (0, 8)),
              (None, (4, 5.5)), (None, (4, 1.5)), (87, (8, -1)), (88, (8, -1)), (112, (4, -4)), (113, (4, -4)),
              (None, (2, -5.8)), (None, (-2, -5.8)), (150, (-5, -8)), (151, (-5, -8)), (200, (-7, -1)),
              (201, (-7, -1)), (None, (-5, 1)), (None, (-3.5, 1.2)), (None, (-2, 1)), (225, (0, 0)), (250, (0, 0))],
    "quick": [(0, (-2.5, 0)), (18, (2.5, 0)), (20, (2.5, 0))],
}


def route(name: str, shape_preserving: bool = True, z: float = 0.6) -> PiecewisePolynomial:
    """p_WO(t) through ROUTES[name] (3x1): cubic shape-preserving or first-order hold."""
    xy = np.array([p for _, p in ROUTES[name]], float)
    t = [tt for tt, _ in ROUTES[name]]
    known = [k for k, tk in enumerate(t) if tk is not None]
    for i, j in zip(known, known[1:]):  # the via points between two timed points: constant speed
        arc = np.r_[0, np.cumsum(np.linalg.norm(np.diff(xy[i: j + 1], axis=0), axis=1))]
        for k in range(i + 1, j):
            t[k] = t[i] + (t[j] - t[i]) * arc[k - i] / arc[-1]
    vals = np.vstack([xy.T, np.full(len(t), z)])
    t = np.array(t, float)
    if shape_preserving:
        return PiecewisePolynomial.CubicShapePreserving(t, vals, True)
    return PiecewisePolynomial.FirstOrderHold(t, vals)


def with_footprint(s, **kw):
    return dataclasses.replace(s, footprint=dataclasses.replace(s.footprint, **kw))


def grown_boundary(poly: np.ndarray, r: float, per_edge: int = 50, per_arc: int = 90) -> np.ndarray:
    """Dense points on the boundary of the CCW polygon grown by a disc of radius r."""
    pts = []
    for a, b in zip(poly, np.roll(poly, -1, 0)):
        e = b - a
        nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        pts.append(a + nrm * r + np.linspace(0, 1, per_edge)[:, None] * e)
    for prev, v, nxt in zip(np.roll(poly, 1, 0), poly, np.roll(poly, -1, 0)):
        n0 = np.array([v[1] - prev[1], prev[0] - v[0]])
        n1 = np.array([nxt[1] - v[1], v[0] - nxt[0]])
        a0, a1 = math.atan2(n0[1], n0[0]), math.atan2(n1[1], n1[0])
        a1 = a1 if a1 >= a0 else a1 + 2 * np.pi
        th = np.linspace(a0, a1, per_arc)
        pts.append(v + r * np.stack([np.cos(th), np.sin(th)], 1))
    return np.vstack(pts)


def superellipse_F(b, c, a, n):
    return np.sum(np.abs((np.asarray(b) - c) / a) ** n, axis=-1)


# --------------------------------------------------------------------------- super-ellipses


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_obstacles_inside_their_superellipses(path):
    # An obstacle's super-ellipses: one, or one per piece of a long prism; their union holds the polygon
    # within {F <= 1} and the polygon grown by the base radius and margin within {F < rho}, tightly.
    s = load_scenario(path)
    r = s.team.base.radius + s.footprint.obstacle_margin
    ses = scenario_superellipses(s)
    assert list(dict.fromkeys(se.name for se in ses)) == [o.name for o in s.obstacles]
    for obs in s.obstacles:
        mine = [se for se in ses if se.name == obs.name]
        poly = obs.footprint
        edges = poly[:, None, :] + np.linspace(0, 1, 100)[None, :, None] * (np.roll(poly, -1, 0) - poly)[:, None, :]
        F = lambda b: np.min([superellipse_F(b, se.center, se.a, se.exponent) for se in mine], axis=0)  # noqa: E731
        G = lambda b: np.min([superellipse_F(b, se.center, se.a, se.exponent) / se.rho for se in mine], axis=0)  # noqa: E731
        assert all(se.rho >= 1 and se.exponent == s.footprint.superellipse_exponent for se in mine)
        assert np.all(F(edges.reshape(-1, 2)) <= 1 + 1e-9), obs.name  # O_proj inside {F <= 1}
        grown = grown_boundary(poly, r)
        assert np.all(G(grown) < 1), obs.name  # base disc outside the polygon wherever F >= rho
        assert G(grown).max() > 1 - 1e-3, f"{obs.name}: the fit is not tight"
        for se in mine:
            assert superellipse_F(se.polygon, se.center, se.a, se.exponent).max() == pytest.approx(1.0, rel=1e-6)


def test_long_walls_fitted_piece_by_piece():
    # wall_gap's 6 m x 1 m walls are cut into 1 m pieces; the union adds a quarter of the single fit's area
    # beyond the grown wall, and bulges 0.04 m (not 0.33 m) past the wall's end into the gap.
    s = load_scenario(DATA / "wall_gap.yaml")
    ses = scenario_superellipses(s)
    assert [se.name for se in ses] == ["wall_north"] * 6 + ["wall_south"] * 6
    row = next(r for r in area_report(ses) if r["obstacle"] == "wall_north")
    assert row["pieces"] == 6 and row["area_polygon"] == pytest.approx(6.0)
    assert row["area_grown"] == pytest.approx(6.0 + 14.0 * 0.35 + math.pi * 0.35**2)
    assert 0 < row["added_vs_grown"] < 0.3 * (row["single_area_F_lt_rho"] - row["area_grown"])
    tip = min(se.center[1] - se.semi_axes[1] for se in ses if se.name == "wall_north")
    assert 0.85 - 0.35 - 0.05 < tip < 0.85 - 0.35  # the grown end at y = 0.5 m
    one = scenario_superellipses(s, with_footprint(s, superellipse_max_aspect=10.0).footprint)
    assert len(one) == 2 and one[0].center[1] - one[0].semi_axes[1] < 0.2


def test_area_report_adds_positive_area():
    s = load_scenario(DATA / "paper.yaml")
    rows = area_report(scenario_superellipses(s))
    assert [r["obstacle"] for r in rows] == [o.name for o in s.obstacles]
    for r in rows:
        assert r["pieces"] == 1 and r["single_area_F_lt_rho"] == r["area_F_lt_rho"]  # no wall longer than 2.5:1
        assert r["area_F_lt_rho"] > r["area_grown"] > r["area_polygon"] > 0
        assert r["area_F_le_1"] > r["area_polygon"]


def test_exponent_changes_the_fit():
    s = load_scenario(DATA / "quick.yaml")
    se4 = scenario_superellipses(s)[0]
    se8 = scenario_superellipses(s, with_footprint(s, superellipse_exponent=8).footprint)[0]
    assert se8.area() < se4.area()  # boxier: tighter around a box


# --------------------------------------------------------------------------- independent plan checks


def check_plan(s, p_WO, plan, tol=1e-5):
    """Every constraint of eq_passage:opt from the plan's arrays alone."""
    prm, N = s.footprint, s.team.n_robots
    K = prm.n_steps
    t = np.linspace(p_WO.start_time(), p_WO.end_time(), K + 1)
    p = np.array([p_WO.value(tk).ravel() for tk in t])
    b = plan.b
    assert b.shape == (K + 1, N, 2) and np.allclose(plan.times, t)
    # line_passage:obstacle
    for se in plan.superellipses:
        F = superellipse_F(b, se.center, se.a, se.exponent)
        assert F.min() >= se.rho * (1 - tol), se.name
    # bases never overlap a true polygon at the knots (margin of the super-ellipse covers them)
    r = s.team.base.radius
    for obs in s.obstacles:
        assert signed_distance_polygon(b.reshape(-1, 2), obs.footprint).min() >= r + s.footprint.obstacle_margin - 1e-6
    # min base distance and line_passage:object_height
    dist = [np.linalg.norm(b[:, i] - b[:, j], axis=1) for i in range(N) for j in range(i + 1, N)]
    assert np.min(dist) >= prm.min_base_distance - tol
    nominal = nominal_base_positions(s, p[0, :2])
    spread0 = np.mean([np.linalg.norm(nominal[i] - nominal[j]) for i in range(N) for j in range(i + 1, N)])
    z_obj = p[0, 2] + prm.kappa * spread0 - prm.kappa * np.mean(dist, axis=0)
    assert np.abs(z_obj - p[:, 2]).max() <= prm.height_tolerance + tol
    # the anchor: line_passage:centroid (paper) or the reach band
    if prm.formulation == "paper":
        assert np.linalg.norm(b.mean(axis=1) - p[:, :2], axis=1).max() <= prm.centroid_tolerance + tol
    else:
        check_reach_band(s, p, b, tol)
    # line_passage:smooth, :init, :final, workspace
    eta = prm.max_base_speed * (t[1] - t[0])
    assert np.abs(np.diff(b, axis=0)).max() <= eta + tol
    assert np.allclose(b[0], nominal, atol=1e-9)
    assert np.allclose(b[-1].mean(axis=0), p[-1, :2], atol=tol)
    assert b[..., 0].min() >= s.workspace.x[0] + r - tol and b[..., 0].max() <= s.workspace.x[1] - r + tol
    assert b[..., 1].min() >= s.workspace.y[0] + r - tol and b[..., 1].max() <= s.workspace.y[1] - r + tol
    # the report agrees with what was measured here
    rep = plan.report
    assert rep.min_base_distance_m == pytest.approx(np.min(dist), abs=1e-9)
    assert rep.max_base_step_m <= eta + tol
    assert rep.min_superellipse_margin >= -tol * 10


def check_reach_band(s, p, b, tol=1e-5):
    """Every base within reach_max of its grasp point and reach_object_distance from the object centre."""
    c, sn = math.cos(math.radians(s.object.yaw_deg)), math.sin(math.radians(s.object.yaw_deg))
    g = p[:, None, :2] + grasp_points_O(s)[:, :2] @ np.array([[c, -sn], [sn, c]]).T
    assert np.linalg.norm(b - g, axis=-1).max() <= s.footprint.reach_max + tol
    assert np.linalg.norm(b - p[:, None, :2], axis=-1).min() >= s.footprint.reach_object_distance - tol


@pytest.mark.parametrize("formulation", ["reach", "paper"])
def test_step_rows_and_cost_match_their_formulas_and_derivatives(formulation):
    """The rows of eq. (12) (compiled by numba) against the formulas with the super-ellipses' own F and
    plain numpy, and their Jacobians against central differences, for teams of 2 to 6 and 0 to 3 obstacles."""
    s = load_scenario(DATA / "quick.yaml")
    s = dataclasses.replace(s, footprint=dataclasses.replace(s.footprint, formulation=formulation))
    pr0 = build_problem(s, plan_object(s).object_trajectory, s.footprint.n_steps)
    rng = np.random.default_rng(3)
    for N in (2, 3, 4, 5, 6):
        pairs = np.array(list(itertools.combinations(range(N), 2)))
        pr = dataclasses.replace(pr0, N=N, pairs=pairs, alpha=rng.uniform(0.5, 1.5, len(pairs)),
                                 g=rng.normal(0, 2, (pr0.K + 1, N, 2)), reach_max=np.full(N, 0.8),
                                 reach_object_distance=np.full(N, 0.4))
        for k, L in ((0, 0), (pr.K // 2, 2), (pr.K - 1, 3)):
            ses = list(scenario_superellipses(s))[:L]
            fun, lb, ub = step_rows(pr, k, ses)
            b = pr.p[k, :2] + rng.normal(0, 1.0, (N, 2))
            y, J = fun(b.ravel())
            assert y.shape == lb.shape == ub.shape and J.shape == (len(y), 2 * N)
            n = s.footprint.superellipse_exponent
            obstacles = [(se.F(b[i]) / se.rho) ** (1 / n) - 1 for i in range(N) for se in ses]
            dist = [np.linalg.norm(b[i] - b[j]) for i, j in pairs]
            height = pr.z_ref - pr.params.kappa * np.mean(dist) - pr.p[k, 2]
            expected = obstacles + [d**2 for d in dist] + [height]
            if formulation == "paper":
                expected += [np.sum(((b.mean(axis=0) - pr.c[k]) / pr.params.centroid_tolerance) ** 2)]
            else:
                expected += list(np.linalg.norm(b - pr.g[k], axis=1)) + list(np.linalg.norm(b - pr.p[k, :2], axis=1))
            np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12)
            z, h = b.ravel(), 1e-6
            J_fd = np.array([(fun(z + h * e)[0] - fun(z - h * e)[0]) / (2 * h) for e in np.eye(2 * N)]).T
            np.testing.assert_allclose(J, J_fd, atol=1e-6 * max(1.0, np.abs(J).max()))
        cost = pair_cost(pr)
        b = rng.normal(0, 1.0, 2 * N)
        e = np.array([np.linalg.norm(b.reshape(N, 2)[i] - b.reshape(N, 2)[j]) ** 2 for i, j in pairs]) - pr.alpha**2
        assert cost(b) == pytest.approx(pr.params.pair_weight * e @ e, rel=1e-12)
        grad = cost(InitializeAutoDiff(b)).derivatives()
        grad_fd = [(cost(b + 1e-6 * d) - cost(b - 1e-6 * d)) / 2e-6 for d in np.eye(2 * N)]
        np.testing.assert_allclose(grad, grad_fd, rtol=1e-5, atol=1e-6)


def test_quick_plan_satisfies_every_constraint(tmp_path):
    s = load_scenario(DATA / "quick.yaml")
    p_WO = route("quick")
    plan = plan_footprints(s, p_WO)
    check_plan(s, p_WO, plan)
    # the formation changes in the passage: bases closer than nominal somewhere
    d12 = np.linalg.norm(plan.b[:, 1] - plan.b[:, 2], axis=1)
    assert d12.min() < d12[0] - 0.1
    # holonomic yaw faces the object
    k = 10
    to_obj = p_WO.value(plan.times[k]).ravel()[:2] - plan.b[k]
    assert np.allclose(np.cos(plan.yaw[k]), to_obj[:, 0] / np.linalg.norm(to_obj, axis=1))
    # trajectories: same clock, through the knots
    traj = plan.trajectory(1)
    assert traj.start_time() == p_WO.start_time() and traj.end_time() == p_WO.end_time()
    assert np.allclose(traj.value(plan.times[7]).ravel(), [*plan.b[7, 1], plan.yaw[7, 1]])
    # CSV and summary
    out = tmp_path / "base_trajectories.csv"
    write_base_trajectories_csv(plan, out)
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["t", "robot", "x", "y", "yaw"] and len(rows) == (s.footprint.n_steps + 1) * s.team.n_robots
    assert float(rows[3 * 5 + 2]["x"]) == pytest.approx(plan.b[5, 2, 0], abs=1e-6)
    summary = footprint_summary(plan)
    assert set(summary) == {"footprint_time_s", "min_superellipse_margin", "min_base_distance_m", "max_base_step_m",
                            "max_base_grasp_distance_m", "min_base_object_distance_m", "min_base_path_clearance_m",
                            "footprint_formulation_used", "footprint_fallback_reason"}
    assert summary["max_base_grasp_distance_m"] <= s.footprint.reach_max + 1e-5
    assert summary["min_base_object_distance_m"] >= s.footprint.reach_object_distance - 1e-5
    assert summary.pop("footprint_formulation_used") == "reach" and summary.pop("footprint_fallback_reason") is None
    assert all(isinstance(v, float) for v in summary.values())
    assert summary["min_base_path_clearance_m"] == plan.report.min_true_clearance_m > -0.05


def test_quick_plan_first_order_hold_object():
    s = load_scenario(DATA / "quick.yaml")
    p_WO = route("quick", shape_preserving=False)
    check_plan(s, p_WO, plan_footprints(s, p_WO))


@pytest.mark.slow
@pytest.mark.parametrize("shape_preserving", [True, False], ids=["cubic", "foh"])
def test_paper_plan_satisfies_every_constraint(shape_preserving):
    s = load_scenario(DATA / "paper.yaml")
    p_WO = route("paper", shape_preserving)
    assert s.clearance(np.array([p_WO.value(t).ravel() for t in np.linspace(0, 250, 2501)])).min() >= 0.5
    plan = plan_footprints(s, p_WO)
    check_plan(s, p_WO, plan)
    assert plan.report.total_time_s < 60


@pytest.mark.slow
def test_nonholonomic_quick_satisfies_the_unicycle():
    s = with_footprint(load_scenario(DATA / "quick.yaml"), holonomic=False)
    p_WO = route("quick")
    plan = plan_footprints(s, p_WO)
    check_plan(s, p_WO, plan)
    db = np.diff(plan.b, axis=0)
    psi = 0.5 * (plan.yaw[1:] + plan.yaw[:-1])
    lateral = -np.sin(psi) * db[..., 0] + np.cos(psi) * db[..., 1]
    assert np.abs(lateral).max() < 1e-5
    dt = plan.times[1] - plan.times[0]
    assert np.abs(np.diff(plan.yaw, axis=0)).max() <= math.radians(s.footprint.max_yaw_rate_deg) * dt + 1e-6
    assert plan.report.max_unicycle_residual_m < 1e-5


# --------------------------------------------------------------------------- infeasible worlds


def quick_with_gap(gap: float):
    """data/quick.yaml with the two blocks `gap` m apart (centred on y = 0)."""
    data = yaml.safe_load((DATA / "quick.yaml").read_text())
    for o, sign in zip(data["obstacles"], (1, -1)):
        o["box"]["center"][1] = sign * (gap / 2 + o["box"]["size"][1] / 2)
    return scenario_from_dict(data)


def test_passage_narrower_than_a_base():
    s = quick_with_gap(0.5)
    with pytest.raises(FootprintInfeasible) as e:
        plan_footprints(s, route("quick"))
    assert set(e.value.obstacles) == {"block_north", "block_south"}
    assert "narrower than a base" in str(e.value)
    lo, hi = e.value.times
    assert 7.0 <= lo <= hi <= 11.0  # the object is in the passage (|x| <= 0.5 m) around t = 9 s
    assert "\n" not in str(e.value)


def test_superellipses_closing_a_passage():
    s = quick_with_gap(0.78)  # wide enough for a base disc (0.70 m) but not between the super-ellipses
    with pytest.raises(FootprintInfeasible) as e:
        plan_footprints(s, route("quick"))
    assert set(e.value.obstacles) == {"block_north", "block_south"} and "super-ellipse" in str(e.value)


def test_object_too_fast_for_the_step_bound():
    s = with_footprint(load_scenario(DATA / "quick.yaml"), max_base_speed=0.05)
    with pytest.raises(FootprintInfeasible) as e:
        plan_footprints(s, route("quick"))
    assert e.value.field == "footprint.max_base_speed" and 0 < e.value.times[0] < e.value.times[1] < 18.0


def test_reconfiguration_too_slow_names_obstacles_and_times():
    # The object's speed (0.28 m/s) passes the a-priori check, but the bases cannot line up in time.
    s = with_footprint(load_scenario(DATA / "quick.yaml"), max_base_speed=0.3)
    with pytest.raises(FootprintInfeasible) as e:
        plan_footprints(s, route("quick"))
    assert e.value.obstacles and set(e.value.obstacles) <= {"block_north", "block_south"}
    lo, hi = e.value.times
    assert 0.0 < lo <= hi < 20.0 and lo <= 11.0 and hi >= 7.0  # around the passage (|x| <= 0.5 m at 7-11 s)
    assert "t = " in str(e.value)


def test_bases_closer_than_their_diameter_is_a_scenario_error():
    s = with_footprint(load_scenario(DATA / "quick.yaml"), min_base_distance=0.5)
    with pytest.raises(ScenarioError, match="footprint.min_base_distance"):
        plan_footprints(s, route("quick"))


def test_paper_formulation_stays_selectable():
    s = with_footprint(load_scenario(DATA / "quick.yaml"), formulation="paper")
    p_WO = route("quick")
    plan = plan_footprints(s, p_WO)
    check_plan(s, p_WO, plan)  # line_passage:centroid
    assert plan.report.max_centroid_error_m <= s.footprint.centroid_tolerance + 1e-5


# --------------------------------------------------------------------------- the reach band


def test_reach_band_boundary_holds_the_grasp():
    """Every point on the boundary of each robot's reach band is a base position from which the
    Panda holds its grasp with the measured margins (mmtrack.model.reach): the band is inside the measured set."""
    s = load_scenario(DATA / "quick.yaml")
    model = ReachModel(s)
    for i in range(s.team.n_robots):
        pts = band_boundary(s, model, i, n=16)
        assert len(pts) > 16
        for b in pts:
            h = model.hold(i, b)
            assert h.ok, (i, b, h.sigma_min)
    # and just outside: beyond reach, and under the object, it does not
    g = model.grasp_point(0)
    assert not model.hold(0, g + (s.footprint.reach_max + 0.1) * model.outward(0)).ok
    assert not model.hold(0, 0.3 * model.outward(0)).ok


@pytest.mark.slow
def test_paper_plan_keeps_every_base_within_reach():
    """The project's own paper plan (MAPS^2, smoothing, footprints): at every knot every base is in its
    reach band, and the Panda holds its grasp from there (IK on the Panda, every knot and robot)."""
    s = load_scenario(DATA / "paper.yaml")
    plan = plan_offline(s)
    p_WO = plan.object.object_trajectory
    p = np.array([p_WO.value(t).ravel() for t in plan.footprint.times])
    check_reach_band(s, p, plan.footprint.b)
    model = ReachModel(s)
    for k in range(len(p)):
        for i in range(s.team.n_robots):
            assert model.hold(i, plan.footprint.b[k, i] - p[k, :2]).ok, (plan.footprint.times[k], i)


# --------------------------------------------------------------------------- a gap between long walls (issue 27)


def test_wall_gap_plans_under_the_default():
    """data/wall_gap.yaml: four robots carry the box through the 1.7 m gap between two 6 m walls in
    their reach bands, the walls fitted piece by piece: no fallback, no re-plan."""
    s = load_scenario(DATA / "wall_gap.yaml")
    plan = plan_offline(s)
    summary = plan.summary()
    assert plan.replans == () and summary["footprint_formulation_used"] == "reach"
    assert summary["footprint_fallback_reason"] is None
    check_plan(s, plan.object.object_trajectory, plan.footprint)
    b = plan.footprint.b
    between = np.abs(b[..., 0]) <= 0.5  # base centres level with the walls
    assert between.any(axis=1).sum() >= 2 and np.abs(b[..., 1][between]).max() <= 0.85 - 0.3


@pytest.mark.slow
def test_wall_gap_refused_with_one_superellipse_per_wall():
    """The issue's report: with one super-ellipse per wall, bulging 0.33 m into the gap, the reach band
    finds no base trajectories along the object's plan, which the paper's formulation passes."""
    s = with_footprint(load_scenario(DATA / "wall_gap.yaml"), superellipse_max_aspect=10.0,
                       fallback_formulation="none")
    p_WO = plan_object(s).object_trajectory
    with pytest.raises(FootprintInfeasible) as e:
        plan_footprints(s, p_WO)
    assert set(e.value.obstacles) <= {"wall_north", "wall_south"} and e.value.obstacles
    paper = with_footprint(s, formulation="paper")
    plan = plan_footprints(paper, p_WO)
    assert plan.formulation == "paper" and plan.fallback_reason is None
    check_plan(paper, p_WO, plan)
    # the default's fallback, on the same plan: the paper's bases, with the reach band's failure as its reason
    fallback = plan_footprints(with_footprint(s, fallback_formulation="paper"), p_WO)
    assert fallback.formulation == "paper" and fallback.fallback_reason == str(e.value)
    assert np.array_equal(fallback.b, plan.b)


# --------------------------------------------------------------------------- footprint-aware re-planning


def gap_world(gap: float, block: float = 1.0, max_replans: int = 3, maps2_iterations: int = 4000,
              fallback: str = "none", strategies: tuple[str, ...] = ()):
    """data/quick.yaml's task over 30 s with two 1 m x `block` blocks `gap` m apart on the straight
    path, room around them (|y| <= 4 m), three robots; the reach band alone unless `fallback`; the
    clearance re-plans alone unless `strategies` (`footprint.replan_strategies`; tests/test_replan.py)."""
    data = yaml.safe_load((DATA / "quick.yaml").read_text())
    data["workspace"] = {"x": [-4, 4], "y": [-4, 4]}
    h = gap / 2 + block / 2
    data["obstacles"] = [{"name": "block_north", "height": 1.2, "box": {"center": [0.0, h], "size": [1.0, block]}},
                         {"name": "block_south", "height": 1.2, "box": {"center": [0.0, -h], "size": [1.0, block]}}]
    data["task"]["horizon"] = 30
    data["task"]["formula"] = "G[28,30](norm(p - [2.5, 0, 0.6]) <= eps) & G[0,30](clearance >= 0.5)"
    data["footprint"] = {"n_steps": 60, "max_replans": max_replans, "fallback_formulation": fallback,
                         "time_budget_s": 900,  # the re-plans are the subject, not a loaded machine's clock
                         "replan_strategies": list(strategies)}
    data["maps2"]["max_iterations"] = maps2_iterations
    return scenario_from_dict(data)


def test_the_default_falls_back_on_the_papers_formulation():
    """Three bases in their reach bands do not fit the 1.2 m gap, which the paper's formulation passes
    (the bases filing through, farther from the object): the default tries it on the same object plan,
    without a re-plan, and plan_summary.json says so."""
    s = gap_world(1.2, fallback="paper")
    plan = plan_offline(s)
    summary = json.loads(json.dumps(plan.summary()))
    assert plan.replans == () and summary["replans"] == []
    assert summary["footprint_formulation_used"] == "paper" == plan.footprint.formulation
    reason = summary["footprint_fallback_reason"]
    assert reason.startswith("obstacles: no collision-free base positions") and "'block_" in reason
    check_plan(with_footprint(s, formulation="paper"), plan.object.object_trajectory, plan.footprint)
    assert plan.footprint.report.max_centroid_error_m <= s.footprint.centroid_tolerance + 1e-5


def test_replanning_takes_the_object_round_a_gap_the_bases_cannot_pass():
    """MAPS^2 goes straight through the 1.2 m gap (0.6 m clearance, the task asks 0.5 m), where three
    bases in their reach bands do not fit; the re-plan asks more clearance from both blocks there
    (the one named and the other side of the gap), and the object goes round one of them."""
    s = gap_world(1.2)
    plan = plan_offline(s)
    assert len(plan.replans) == 1
    r = plan.replans[0]
    assert r["obstacles"] and set(r["obstacles"]) <= {"block_north", "block_south"} and "super-ellipse" in r["reason"]
    assert r["strategy"] == "clearance" and r["passage"].startswith("the passage between 'block_")
    lo, hi = r["times_s"]
    assert 5.0 <= lo <= hi <= 25.0
    named = sorted(c.split("](")[1].split(")")[0] for c in r["change"])
    assert named == ["clearance(block_north", "clearance(block_south"]
    y = plan.samples().p_WO[:, 1]
    assert np.abs(y).max() > 0.6 + 1.0 + 0.5  # beyond a block, with the task's clearance
    # the robustness reported is the scenario's own phi's, and the plan is the footprint planner's
    assert str(plan.object.phi) == str(task_formula(s))
    summary = plan.summary()
    assert summary["stl_robustness_plan"] == plan.object.robustness.value > 0
    assert json.loads(json.dumps(summary))["replans"] == [r]
    p_WO = plan.object.object_trajectory
    check_plan(s, p_WO, plan.footprint)


def test_hopeless_replanning_exhausts_its_budget_naming_obstacles_and_times():
    """Blocks up to the workspace's edge: no way round, and no more clearance in the gap. MAPS^2
    fails on the stronger task with seed 0, then seed 1: the budget (2) is spent, and the last
    footprint failure is raised, naming the blocks and the times."""
    s = gap_world(1.2, block=3.4, max_replans=2, maps2_iterations=300)
    with pytest.raises(FootprintInfeasible) as e:
        plan_offline(s)
    err = e.value
    assert err.obstacles and set(err.obstacles) <= {"block_north", "block_south"} and err.field == "obstacles"
    assert 5.0 <= err.times[0] <= err.times[1] <= 25.0
    assert str(err).endswith("(after 2 re-plans of the object)") and "\n" not in str(err)
    assert "the passage between 'block_north' and 'block_south' (1.20 m wide; the team needs at least " in str(err)
    assert "tried formulations reach on 1 object plan(s), re-plans: G[" in str(err)
    assert [r["seed"] for r in err.replans] == [0, 1]
    assert all(r["object_plan"].startswith("failed: MAPS^2") for r in err.replans)


@pytest.mark.slow
def test_segments_cutting_a_corner_double_the_knots():
    """gen-s211-n3-k3-either: on 1 s knots a base's straight segment between two knots cuts an obstacle's
    corner by 11 cm (the closed loop then ended in a contact); the plan is made again on twice the knots,
    whose segments clear every polygon."""
    s = scenario_from_dict(generate_world(211, 3, 3, "either"))
    plan = plan_offline(s)
    report = plan.footprint.report
    assert report.solver_status.startswith("knots doubled (segments cut an obstacle by 0.11")
    assert len(plan.footprint.times) == 2 * s.footprint.n_steps + 1
    assert report.min_true_clearance_m > 0 and report.min_superellipse_margin > -1e-6


def test_long_runs_are_cut_at_steps_the_warm_start_keeps():
    kept = np.ones(200, bool)
    assert split_run((5, 40), kept, 60) == [(5, 40)]
    pieces = split_run((1, 150), kept, 60)
    assert all(e - s + 1 <= 60 for s, e in pieces)
    assert pieces[0][0] == 1 and pieces[-1][1] == 150
    assert all(b[0] == a[1] + 2 for a, b in zip(pieces, pieces[1:]))  # one fixed step between two windows
    kept[45:70] = False  # a cut only where the warm start keeps its rows
    pieces = split_run((1, 150), kept, 60)
    assert all(kept[a[1] + 1] for a in pieces[:-1]) and pieces[0] == (1, 43)
    kept[:] = False
    assert split_run((1, 150), kept, 60) == [(1, 150)]


def test_the_window_length_is_the_scenarios():
    """quick's one run of steps near the passage, solved with `footprint.max_window_steps` at a third of
    its length: windows no longer, one fixed step between two, the same run covered, every row kept."""
    s = load_scenario(DATA / "quick.yaml")
    p_WO = route("quick")
    (run,) = plan_on_knots(s, p_WO, s.footprint.n_steps).report.windows
    short = with_footprint(s, max_window_steps=(run[1] - run[0] + 1) // 3)
    plan = plan_on_knots(short, p_WO, short.footprint.n_steps)
    windows = plan.report.windows
    assert len(windows) > 1 and max(e - k + 1 for k, e in windows) <= short.footprint.max_window_steps
    assert windows[0][0] == run[0] and windows[-1][1] == run[1]
    assert all(b[0] == a[1] + 2 for a, b in zip(windows, windows[1:]))
    check_plan(short, p_WO, plan)


@pytest.mark.parametrize("key, value", [("max_window_steps", 1), ("march_retries", -1), ("march_remarches", -1),
                                        ("march_starts", -1)])
def test_the_march_and_window_fields_are_bounded(key, value):
    data = yaml.safe_load((DATA / "quick.yaml").read_text())
    data["footprint"][key] = value
    with pytest.raises(ScenarioError, match=f"footprint.{key}"):
        scenario_from_dict(data)


@pytest.mark.slow
def test_a_long_run_of_steps_is_solved_in_windows():
    """gen-s35-n4-k4-mixed: four passages and free obstacles keep the bases near an obstacle for 148
    steps in a row; as one SNOPT window that took 460 s (on twice the knots), in windows of at most
    `footprint.max_window_steps` it takes seconds and the plan keeps every constraint."""
    s = scenario_from_dict(generate_world(35, 4, 4, "mixed"))
    p_WO = plan_object(s).object_trajectory
    plan = plan_on_knots(s, p_WO, s.footprint.n_steps)
    windows = plan.report.windows
    assert max(e - s_ + 1 for s_, e in windows) <= s.footprint.max_window_steps
    assert any(b[0] == a[1] + 2 for a, b in zip(windows, windows[1:]))  # a run was cut
    check_plan(s, p_WO, plan)


@pytest.mark.slow
def test_five_robots_get_windows_of_a_team_of_fours_variables():
    """gen-s0-n5-k2-sequence: five robots' windows are at most max_window_steps 4 / 5 = 48 steps (as many
    variables as four robots' 60); in windows of 60 steps SNOPT took 118 s, in these under 30 s
    (benchmarks/world_suite.py times it)."""
    s = scenario_from_dict(generate_world(0, 5, 2, "sequence"))
    p_WO = plan_object(s).object_trajectory
    plan = plan_on_knots(s, p_WO, s.footprint.n_steps)
    assert window_steps(build_problem(s, p_WO, s.footprint.n_steps)) == s.footprint.max_window_steps * 4 // 5 == 48
    windows = plan.report.windows
    assert max(e - s_ + 1 for s_, e in windows) <= 48 < s.footprint.n_steps and len(windows) >= 2
    r = plan.report  # recomputed from the plan's arrays (check_plan's final centroid is the ring's)
    assert r.solver_status.endswith("all optimal") and r.min_superellipse_margin >= -1e-6
    assert r.min_base_distance_m >= s.footprint.min_base_distance - 1e-6 and r.max_base_step_m <= r.step_bound_m + 1e-6


@pytest.mark.slow
def test_nonholonomic_paper_world_plans_from_the_holonomic_warm_start():
    """The paper's world with unicycle bases: warm-started from the holonomic plan and solved in windows
    (benchmarks/footprint_scaling.py --unicycle times it); unicycle-feasible to 1e-5 m, clear of every
    super-ellipse, the yaw steps within the rate bound."""
    s = with_footprint(load_scenario(DATA / "paper.yaml"), holonomic=False, time_budget_s=900)
    p_WO = route("paper")
    plan = plan_footprints(s, p_WO)
    check_plan(s, p_WO, plan)
    r = plan.report
    assert r.max_unicycle_residual_m < 1e-5 and r.min_superellipse_margin > -1e-6
    dt = plan.times[1] - plan.times[0]
    assert r.max_yaw_step_rad <= math.radians(s.footprint.max_yaw_rate_deg) * dt + 1e-6
    assert len(r.windows) > 1  # not one problem over all K steps
