"""MAPS^2: satisfies phi on the data scenarios, respects speed and clearance, deterministic."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mmtrack.maps2 import Maps2Error, _project_balls, compile_tasks, plan_maps2
from mmtrack.scenario import load_scenario
from mmtrack.stl import robustness
from mmtrack.stl_parser import parse_formula
from mmtrack.task import task_formula

DATA = Path(__file__).resolve().parent.parent / "data"


def check_plan(s, phi, result):
    """Positive robustness and clearance on a dense grid (1 cm of motion), speed limit on every segment."""
    assert result.robustness.value > 0
    t = np.arange(0.0, s.task.horizon + 1e-9, 0.01)
    x = result.p_WO(t)
    assert robustness(phi, t, x) > 0
    assert s.clearance(x).min() > 0.5  # phi's own clearance requirement
    speed = np.linalg.norm(np.diff(result.positions, axis=0), axis=1) / np.diff(result.times)
    assert speed.max() <= s.task.max_object_speed
    assert result.times[0] == 0 and np.allclose(result.positions[0], s.object.start)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_quick_satisfies_phi(seed):
    s = load_scenario(DATA / "quick.yaml")
    phi = task_formula(s)
    check_plan(s, phi, plan_maps2(phi, s, seed))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_satisfies_phi(seed):
    s = load_scenario(DATA / "paper.yaml")
    phi = task_formula(s)
    check_plan(s, phi, plan_maps2(phi, s, seed))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3, 10))
def test_paper_satisfies_phi_more_seeds(seed):
    test_paper_satisfies_phi(seed)


def test_same_seed_same_plan():
    s = load_scenario(DATA / "paper.yaml")
    phi = task_formula(s)
    a, b = plan_maps2(phi, s, 5), plan_maps2(phi, s, 5)
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.iterations == b.iterations and a.robustness == b.robustness
    c = plan_maps2(phi, s, 6)
    assert not np.array_equal(a.times, c.times)


def test_growth_history():
    s = load_scenario(DATA / "quick.yaml")
    r = plan_maps2(task_formula(s), s, 0)
    t0, _ = r.upto(0)
    assert list(t0) == [0.0]
    assert len(r.upto(r.iterations)[0]) == len(r.times)
    assert r.history[0][0] == 0 and r.history[-1][1] == r.robustness.value


def quick_with(formula, **maps2):
    s = load_scenario(DATA / "quick.yaml")
    s = dataclasses.replace(s, task=dataclasses.replace(s.task, formula=formula),
                            maps2=dataclasses.replace(s.maps2, **maps2))
    return s, task_formula(s)


def test_nested_always_eventually_and_eventually_always():
    # Visit x >= -1.5 in every 6 s window of [2, 12], and dwell 2 s at (1.5, 0) some time in [13, 16].
    s, phi = quick_with(
        "G[2,12](F[0,6](x >= -1.5)) & F[13,16](G[0,2](norm(p - [1.5, 0, 0.6]) <= eps)) & G[0,20](clearance >= 0.5)"
    )
    kinds = sorted(t.kind for t in compile_tasks(phi))
    assert kinds == ["FG", "G", "GF"]
    for seed in (0, 1, 2):
        check_plan(s, phi, plan_maps2(phi, s, seed))


def test_negation_is_pushed_into_predicates():
    s, phi = quick_with("!F[0,20](clearance <= 0.5) & !G[15,18](norm(p - [2.5, 0, 0.6]) >= eps)")
    assert [t.kind for t in compile_tasks(phi)] == ["G", "F"]
    check_plan(s, phi, plan_maps2(phi, s, 0))


def test_outside_the_fragment_is_a_clear_error():
    with pytest.raises(Maps2Error, match="cannot handle"):
        compile_tasks(parse_formula("G[0,1](x >= 0 | y >= 0)"))
    with pytest.raises(Maps2Error, match="cannot handle"):
        compile_tasks(parse_formula("(x >= 0) U[0,1] (y >= 0)"))


def test_budget_exhausted_names_failing_conjuncts():
    s, phi = quick_with("G[18,20](norm(p - [2.5, 0, 0.6]) <= eps) & G[0,20](clearance >= 0.5)", max_iterations=1)
    with pytest.raises(Maps2Error) as err:
        plan_maps2(phi, s, 0)
    msg = str(err.value)
    assert "in 1 iterations" in msg and "G[18, 20](norm(p - [2.5, 0, 0.6]) <= eps) (robustness" in msg
    assert "clearance" not in msg  # that conjunct holds
    assert err.value.best is not None and "\n" not in msg


def test_project_balls_is_the_closest_point_of_the_intersection():
    rng = np.random.default_rng(3)
    for _ in range(30):
        c1, c2 = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        d = np.linalg.norm(c1 - c2)
        r1 = rng.uniform(0.1, 1.5)
        r2 = max(d - r1 + 0.05, rng.uniform(0.1, 1.5))
        x = rng.uniform(-3, 3, 3) if rng.random() < 0.7 else c1 + 0.5 * rng.uniform(-r1, r1, 3)
        y = _project_balls(x, [(c1, r1), (c2, r2)])
        assert np.linalg.norm(y - c1) <= r1 + 1e-9 and np.linalg.norm(y - c2) <= r2 + 1e-9
        cloud = rng.normal(size=(20000, 3))
        cloud = c1 + cloud / np.linalg.norm(cloud, axis=1)[:, None] * r1 * rng.uniform(0, 1, (20000, 1)) ** (1 / 3)
        cloud = cloud[np.linalg.norm(cloud - c2, axis=1) <= r2]
        if len(cloud):
            assert np.linalg.norm(y - x) <= np.linalg.norm(cloud - x, axis=1).min() + 1e-9
