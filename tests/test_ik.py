"""Online IK (eq_passage:ik): collision-cost gradients, a passage of data/quick.yaml, failure handling."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.math import RollPitchYaw

from mmtrack.config.scenario import scenario_from_dict
from mmtrack.online.collision import PairCache, Potential
from mmtrack.online.ik import OnlineIK, run_references, straight_references
from mmtrack.planning.plan import plan_offline

DATA = Path(__file__).resolve().parent.parent / "data"
GRASP_TOLERANCE = 2e-3  # m: the IKParams default, the acceptance threshold of every solve


@pytest.fixture(scope="module")
def ik(quick):
    return OnlineIK(quick)


@pytest.fixture(scope="module")
def passage_run(ik, quick):
    """Solves along a straight path from the object's start through the passage at x = 0."""
    refs = straight_references(quick, x_end=1.2)
    return refs, run_references(ik, refs)


def test_potential_shape():
    pot = Potential(alpha=200.0, d_safe=0.05, weight=1.0)
    d = np.linspace(-0.04, 0.4, 200)
    phi, dphi = pot(d)
    assert pot(np.array([0.05]))[0][0] == pytest.approx(1.0)  # phi(d_safe) = k
    assert np.all(dphi < 0)  # pushes pairs apart for every d > -d_safe
    assert pot(np.array([pot.cutoff]))[0][0] == pytest.approx(1e-4)
    h = 1e-7
    assert np.allclose(dphi, (pot(d + h)[0] - pot(d - h)[0]) / (2 * h), rtol=1e-5)
    assert np.allclose(phi, pot.weight_of(d) * np.exp(-pot.alpha * (d - pot.d_safe) ** 2))
    # What the IK sums: phi less its tangent at the cutoff, zero with zero slope there (the screening
    # changes nothing), within phi(c) (1 + 2 alpha (c + d_safe)^2) of phi for d >= -d_safe (2.4e-3 k
    # here, where phi is 7 k at contact), decreasing up to the cutoff.
    c = pot.cutoff
    phi_t, dphi_t = pot.truncated(np.array([c - 1e-9, c, c + 1e-3]))
    assert np.allclose(phi_t, 0.0, atol=1e-12) and np.allclose(dphi_t, 0.0, atol=1e-9)
    phi_t, dphi_t = pot.truncated(d)
    bound = pot(np.array([c]))[0][0] * (1 + 2 * pot.alpha * (c + pot.d_safe) ** 2)
    assert bound < 2.5e-3 and np.all(np.abs(phi_t - phi) <= bound) and np.all(dphi_t[d < c] < 0)
    assert np.allclose(dphi_t, (pot.truncated(d + h)[0] - pot.truncated(d - h)[0]) / (2 * h), rtol=1e-5, atol=1e-9)


def test_passage_keeps_clear_and_grasped(passage_run):
    refs, records = passage_run
    assert any(r.collision_active for r in records) and not records[0].collision_active
    assert max(r.cost_collision for r in records) > 0.01  # the passage is tight: the cost acts
    for r in records:
        assert np.all(np.isfinite(r.q_des))
        assert r.min_distance > 0.0 and r.min_self_distance > 0.0
        assert r.grasp_error_p < GRASP_TOLERANCE and r.grasp_error_R < GRASP_TOLERANCE / 0.2
    assert sum(r.success for r in records) >= 0.95 * len(records)
    assert np.median([r.object_error for r in records]) < 0.01
    steps = np.abs(np.diff([r.q_des for r in records], axis=0)).max()
    assert steps < 0.5  # no jumps between consecutive targets


def test_gradients_agree_between_routes_and_with_finite_differences(ik, passage_run):
    refs, records = passage_run
    k = int(np.argmax([r.cost_collision for r in records]))
    x0 = ik.x_of(records[k].q_des)
    rng = np.random.default_rng(0)
    for trial in range(2):
        x = x0 + 0.01 * trial * rng.standard_normal(len(x0))
        a = ik.collision_terms(x, "analytic")
        b = ik.collision_terms(x, "autodiff")
        assert a.n_pairs == b.n_pairs > 0
        assert a.cost_obstacle == pytest.approx(b.cost_obstacle, rel=1e-9) and a.cost_obstacle > 0
        assert a.cost_self == pytest.approx(b.cost_self, rel=1e-9, abs=1e-12)
        assert np.allclose(a.grad_obstacle, b.grad_obstacle, atol=1e-9)
        assert np.allclose(a.grad_self, b.grad_self, atol=1e-9)
        h = 1e-6
        for j in range(len(x)):
            e = np.zeros(len(x))
            e[j] = h
            fd = (ik.collision_terms(x + e, "analytic").cost_obstacle
                  - ik.collision_terms(x - e, "analytic").cost_obstacle) / (2 * h)
            assert fd == pytest.approx(a.grad_obstacle[j], abs=1e-5)


def test_analytic_distances_are_drakes_query(ik, passage_run):
    """The analytic route's closed-form distances and normals equal Drake's double-valued
    ComputeSignedDistancePairClosestPoints, for pairs apart and penetrating (centre inside a box)."""
    _, records = passage_run
    route, g = ik.routes["analytic"], ik.ik_team.geometry
    near = records[int(np.argmax([r.cost_collision for r in records]))].q_des
    inside = near.copy()
    inside[ik.layout.base_xy[0]] = [0.0, 0.9]  # robot 0's base centre 0.1 m inside block_north (y >= 0.8)
    checked = {"apart": 0, "penetrating": 0}
    for q_robots in (near, inside):
        q, _ = ik.layout.plant_positions(ik.x_of(q_robots))
        s, n = route.pairs(q, True, True)
        d = np.concatenate([s.obstacle[2], s.spheres[2], s.object_box[1]])
        query = ik.ik_team.team.scene_graph.get_query_output_port().Eval(ik.ik_team.sg_context)
        for (a, b), d_k, n_k in zip(s.gid_pairs(g), d, n):
            r = query.ComputeSignedDistancePairClosestPoints(a, b)
            sign = 1.0 if r.id_A == a else -1.0  # Drake may return the pair as (B, A)
            assert r.distance == pytest.approx(d_k, abs=1e-12)
            assert np.allclose(sign * r.nhat_BA_W, n_k, atol=1e-9)
            checked["penetrating" if d_k < 0 else "apart"] += 1
    assert checked["apart"] > 5 and checked["penetrating"] >= 2


def test_pair_cache_gives_the_full_screenings_terms(ik, passage_run):
    """Terms from a solve's candidate pairs equal those of screening every pair, to the bit, at points
    near the screening and beyond its margin (where it screens again)."""
    refs, records = passage_run
    route, L = ik.routes["analytic"], ik.layout
    rec = max(records, key=lambda r: r.cost_collision)
    x0 = L.join(rec.q_des, rec.p_WO, rec.rpy_WO)
    rng = np.random.default_rng(3)
    cache = PairCache()
    for scale in (0.0, 1e-3, 1e-2, 2e-2, 0.1, 1e-2, 0.0):
        q, dq_dx = L.plant_positions(x0 + scale * rng.normal(size=L.nx))
        a, b = route.evaluate(q, dq_dx, True, True, cache), route.evaluate(q, dq_dx, True, True)
        assert a.n_pairs == b.n_pairs > 0 and a.cost_obstacle == b.cost_obstacle > 0 and a.cost_self == b.cost_self
        assert np.array_equal(a.grad_obstacle, b.grad_obstacle) and np.array_equal(a.grad_self, b.grad_self)
    assert 2 <= cache.screenings < 7  # screened again beyond the margin, not at every evaluation


def test_teams_built_in_one_process_solve_alike(ik, quick, passage_run):
    """A second IK in the same process (its geometry ids are higher) gives the same answers to the bit:
    the collision pairs are in registration order, not in the order of the ids' values."""
    refs, records = passage_run

    def names(o: OnlineIK) -> list[str]:
        inspector = o.ik_team.team.scene_graph.model_inspector()
        return [inspector.GetName(g) for g in o.ik_team.geometry.gids]

    others = [OnlineIK(quick) for _ in range(2)]  # (with unsorted ids the order changed at the third team)
    assert names(others[0]) == names(others[1]) == names(ik)
    other = others[-1]
    k = next(k for k in range(1, len(records)) if records[k].collision_active)
    for j in (k, k + 1, k + 2):
        a = other.solve(refs.t[j], refs.p_WO[j], refs.b[j], refs.yaw[j], records[j - 1].q_des)
        assert np.array_equal(a.q_des, records[j].q_des)


def test_same_solves_anywhere_in_the_world(ik, quick, passage_run):
    """The world moved by d gives the same solves moved by d (SNOPT's relative step limit works on
    x - x_origin, so it does not depend on where the origin of W is)."""
    d = np.array([30.0, -20.0])
    data = yaml.safe_load((DATA / "quick.yaml").read_text())
    data["workspace"] = {"x": [v + d[0] for v in data["workspace"]["x"]],
                         "y": [v + d[1] for v in data["workspace"]["y"]]}
    for obs in data["obstacles"]:
        obs["box"]["center"] = [obs["box"]["center"][0] + d[0], obs["box"]["center"][1] + d[1]]
    start = data["object"]["start"]
    data["object"]["start"] = [start[0] + d[0], start[1] + d[1], start[2]]
    data["task"]["formula"] = data["task"]["formula"].replace("[2.5, 0, 0.6]", f"[{2.5 + d[0]}, {d[1]}, 0.6]")
    moved = OnlineIK(scenario_from_dict(data))
    refs, records = passage_run
    shift = np.zeros(ik.layout.nr)
    shift[ik.layout.base_xy] = d  # the bases' x, y
    active = [k for k in range(1, len(records)) if records[k].collision_active][:8]
    assert len(active) == 8
    for k in active:
        a = ik.solve(refs.t[k], refs.p_WO[k], refs.b[k], refs.yaw[k], records[k - 1].q_des)
        b = moved.solve(refs.t[k], refs.p_WO[k] + np.r_[d, 0.0], refs.b[k] + d, refs.yaw[k],
                        records[k - 1].q_des + shift)
        assert b.collision_active and b.success == a.success
        assert np.allclose(b.q_des - shift, a.q_des, atol=1e-6)
        assert b.cost_collision == pytest.approx(a.cost_collision, rel=1e-6, abs=1e-9)


def test_bases_off_their_band_are_held_not_forced(quick, passage_run):
    """With a hold (`ik.base_hold` 0.5 m; the default 0 is the paper's band alone), a plan that
    jumps 0.4 m away from the bases (beyond the band nu = 0.25 m) while the object target stays does
    not break the solves: the bases are held (within `base_hold` beyond the band) and move towards
    the plan as far as the arms, holding the object at its target, allow."""
    held = dataclasses.replace(quick, ik=dataclasses.replace(quick.ik, base_hold=0.5))
    ik = OnlineIK(held)
    refs, records = passage_run
    k = 3  # before the passage: free space
    assert not records[k].collision_active
    nu, hold = held.ik.base_tolerance, held.ik.base_hold
    b_plan = refs.b[k] + [0.4, 0.0]
    q = records[k - 1].q_des
    gaps = []
    for _ in range(6):
        rec = ik.solve(refs.t[k], refs.p_WO[k], b_plan, refs.yaw[k], q)
        assert rec.success, rec.reason
        assert rec.object_error < 0.01 and rec.grasp_error_p < GRASP_TOLERANCE
        b = rec.q_des[ik.layout.base_xy]
        gaps.append(float(np.max(np.abs(b - b_plan)) - nu))  # > 0: outside the band
        q = rec.q_des
    assert 0.0 < gaps[0] <= hold  # held outside the band, within the hold
    assert all(np.diff(gaps) <= 1e-9) and gaps[-1] < gaps[0]  # and moving towards the plan


@pytest.mark.slow
def test_a_team_left_behind_in_a_slot_catches_up(monkeypatch):
    """Three robots in a 1.19 m slot (1.15 x their traversal bound, benchmarks/narrowest_passage.py): from
    t = 13.4 s the fixed budget leaves the object short and the update is refused. Without `ik.recovery_hold`
    the band runs on ahead of the held bases and every later update is refused (the team freezes, the
    object ends metres behind); with it the team catches up and the last target is on the plan."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from narrowest_passage import passage_world

    data = passage_world(3, "square", 1.19, "default")
    refs = plan_offline(scenario_from_dict(data)).samples(0.1)
    runs = {}
    for hold in (0.0, 0.3):
        s = scenario_from_dict({**data, "ik": {**data.get("ik", {}), "recovery_hold": hold}})
        runs[hold] = run_references(OnlineIK(s), refs)
    frozen, caught_up = runs[0.0], runs[0.3]
    assert frozen[-1].object_error > 1.0 and sum(not r.success for r in frozen) > 100
    assert caught_up[-1].success and caught_up[-1].object_error < 0.01
    assert sum(not r.success for r in caught_up) < 0.2 * len(caught_up)


def test_unreachable_target_is_flagged_and_never_jumps(ik, quick):
    """An unreachable target is flagged; the returned target is the best feasible iterate when
    it is nearer than the previous target, else the previous target itself; never a jump."""
    q_prev = ik.q_initial
    x_od = np.array(quick.object.start) + [0.0, 0.0, 1.5]  # 1.5 m above the reach of the arms
    b_ref, yaw_ref = q_prev[ik.layout.base_xy], q_prev[ik.layout.yaw]
    errors = [np.linalg.norm(ik.object_pose_of(q_prev)[0] - x_od)]
    held = False
    for _ in range(40):
        rec = ik.solve(0.0, x_od, b_ref, yaw_ref, q_prev)
        assert not rec.success and rec.reason
        # min_distance inf: no obstacle within 1 m
        assert np.all(np.isfinite([rec.cost_total, rec.wall_time])) and rec.min_distance > 0
        assert np.max(np.abs(rec.q_des - q_prev)) <= quick.ik.max_joint_step + 1e-9
        if np.array_equal(rec.q_des, q_prev):
            held = True  # no progress left: the previous target comes back
            break
        assert rec.object_error < errors[-1] and "object target not reached" in rec.reason and "kept" in rec.reason
        errors.append(rec.object_error)
        q_prev = rec.q_des
    assert held and errors[-1] > quick.ik.object_error_tolerance


def test_route_argument_applies_to_one_solve(ik, quick, passage_run):
    """solve(route="autodiff") uses AutoDiff for that solve only: the next solve without `route`
    is the default route's solve, bit for bit."""
    refs, records = passage_run
    k = next(k for k in range(1, len(records)) if records[k].collision_active)
    args = (refs.t[k], refs.p_WO[k], refs.b[k], refs.yaw[k], records[k - 1].q_des)
    autodiff = ik.solve(*args, route="autodiff")
    default = ik.solve(*args)
    analytic = ik.solve(*args, route="analytic")
    assert ik.route == quick.ik.distance_route == "analytic"
    # The routes agree to ~1e-13 but not bit for bit, so q_des tells which one ran.
    assert not np.array_equal(autodiff.q_des, analytic.q_des)
    assert np.array_equal(default.q_des, analytic.q_des) and default.evaluations == analytic.evaluations


def test_decision_layout_maps_x_to_the_plant(ik):
    """Every named part of x lands on the plant coordinate it names; the object pose read back from
    the plant is x's (p_WO, rpy_WO); dq/dx matches finite differences; join() inverts the slicing."""
    L, team, ctx = ik.layout, ik.ik_team.team, ik.ik_team.plant_context
    plant = team.plant
    rng = np.random.default_rng(1)
    x = L.join(rng.uniform(-2, 2, L.nr), rng.uniform(-2, 2, 3), rng.uniform([-1.5, -1.4, -3.0], [1.5, 1.4, 3.0]))
    assert np.array_equal(L.join(x[L.robots], x[L.p_WO], x[L.rpy_WO]), x) and L.nx == len(x) == 10 * L.n + 6
    q, dq_dx = L.plant_positions(x)
    assert np.array_equal(q[team.q_indices], x[L.robots])
    assert np.array_equal(q[[r.q_indices[:2] for r in team.robots]], x[L.base_xy])
    assert np.array_equal(q[[r.q_indices[2] for r in team.robots]], x[L.yaw])
    assert np.array_equal(x[L.posture], np.r_[x[L.robots], x[L.rpy_WO]])
    plant.SetPositions(ctx, q)
    X_WO = plant.EvalBodyPoseInWorld(ctx, team.object_body)
    assert np.allclose(X_WO.translation(), x[L.p_WO], atol=1e-12)
    assert np.allclose(RollPitchYaw(X_WO.rotation()).vector(), x[L.rpy_WO], atol=1e-12)
    h = 1e-6
    fd = np.array([(L.plant_positions(x + h * e)[0] - L.plant_positions(x - h * e)[0]) / (2 * h)
                   for e in np.eye(L.nx)]).T
    assert np.allclose(dq_dx, fd, atol=1e-8)


def test_grasp_rows_and_object_term_match_finite_differences(ik):
    """The compiled grasp rows (rigidp, rigidr), the object term and the base pairs: values at the initial
    grasp (rows ~0) and Jacobians at a perturbed x against central differences."""
    L = ik.layout
    x0 = ik.x_of(ik.q_initial)
    x_od = np.array([0.3, -0.2, 0.8])
    assert np.abs(ik.kinematics(x0, x_od)["res"]).max() < 1e-5
    x = x0 + np.random.default_rng(2).normal(scale=0.05, size=L.nx)
    e, h = ik.kinematics(x, x_od), 1e-6
    assert e["res"].shape == (9 * L.n,) and e["J_res"].shape == (9 * L.n, L.nx)
    plus, minus = ([ik.kinematics(x + sign * h * u, x_od) for u in np.eye(L.nx)] for sign in (1, -1))
    for value, grad, tol in (("res", "J_res", 1e-8), ("base", "J_base", 1e-7), ("c_obj", "g_obj", 1e-3)):
        fd = np.array([(np.atleast_1d(p[value]) - np.atleast_1d(m[value])) / (2 * h) for p, m in zip(plus, minus)]).T
        assert np.allclose(np.atleast_2d(e[grad]), fd, atol=tol, rtol=1e-6), value


def test_grasp_projection_recovers_a_far_iterate(ik):
    """An iterate a third of a metre off the grasp (where a budget can end while the team falls behind a
    moving target) is projected back within the acceptance tolerance, not refused."""
    from mmtrack.online.ik_problem import SolveData

    L = ik.layout
    x0 = ik.x_of(ik.q_initial)
    x = x0.copy()
    x[L.robots] += np.random.default_rng(0).normal(scale=0.1, size=L.nr)
    solve = SolveData(x_od=x0[L.p_WO], origin=x0, lower=ik.limits.lower, upper=ik.limits.upper, route="analytic",
                      obstacles=False, self_pairs=False)
    assert np.abs(ik.problem.evaluate(solve, x, collision=False)["res"]).max() > 0.3
    x_sol = ik._restore_grasp(solve, x)
    assert np.abs(ik.problem.evaluate(solve, x_sol, collision=False)["res"]).max() < 0.1 * GRASP_TOLERANCE


def test_record_fields(passage_run):
    _, records = passage_run
    r = records[len(records) // 2]
    assert r.q_des.shape == (30,) and r.p_WO.shape == (3,) and r.rpy_WO.shape == (3,)
    assert abs(r.rpy_WO[0]) <= math.radians(5) + 1e-9 and abs(r.rpy_WO[1]) <= math.radians(5) + 1e-9
    assert r.wall_time > 0 and r.evaluations > 0 and r.solver_info > 0
