"""The exercise checkers: a correct solution passes, the placeholder is 'not implemented yet',
and typical mistakes fail with a message that names the mistake."""
import math
import subprocess
import sys

import numpy as np
import pytest

from mmtrack import exercises as ex
from mmtrack.exercises.grader import main
from mmtrack.exercises.report import MAX_MESSAGES
from mmtrack.exercises.until_robustness import until_reference

G = 9.81


def placeholder(*args):
    raise NotImplementedError("your code here")


# ----------------------------------------------------------------- solutions and their mistakes


def formation_bases(p, yaw, n, radius, theta0, *, rotate=True, centre=True):
    th = theta0 + 2 * np.pi * np.arange(n) / n
    off = radius * np.stack([np.cos(th), np.sin(th)], axis=1)
    if rotate:
        c, s = math.cos(yaw), math.sin(yaw)
        off = off @ np.array([[c, -s], [s, c]]).T
    return (p if centre else 0) + off


def until_robustness(t, r1, r2, a, b, *, left_from_a=False, closed=True):
    best = -np.inf
    inside = (t >= t[0] + a) & (t <= t[0] + b) if closed else (t > t[0] + a) & (t < t[0] + b)
    for k in np.nonzero(inside)[0]:
        start = np.searchsorted(t, t[0] + a) if left_from_a else 0
        best = max(best, min(r2[k], r1[start : k + 1].min()))
    return best


def hermite_basis(s, *, swap23=False):
    h = [2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2, s**3 - 2 * s**2 + s, s**3 - s**2]
    if swap23:
        h[2], h[3] = h[3], h[2]
    return h


def superellipse(b, c, a, *, power=4):
    return float(np.sum(((np.asarray(b) - c) / a) ** power))


def collision_potential(d, alpha, d_safe, k, *, weight=True, slope_factor=2.0):
    w = k * np.exp(-4 * alpha * d_safe * (d - d_safe)) if weight else k
    phi = w * np.exp(-alpha * (d - d_safe) ** 2)
    return phi, -slope_factor * alpha * (d + d_safe) * phi


def payload_pd_law(plant, context, q_des, kp, kv, payload_kg, *, ff_sign=1.0, gravity=True):
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    tau = -kp * (q - q_des) - kv * v
    if gravity:
        tau = tau - plant.CalcGravityGeneralizedForces(context)
    return tau + ff_sign * ex.tcp_jacobian(plant, context).T @ np.array([0.0, 0.0, payload_kg * G])


def held_target(t, update_times, targets, *, side="right"):
    k = np.searchsorted(update_times, t, side=side) - 1
    return targets[np.clip(k, 0, None)]


CASES = {
    "formation": (ex.check_formation_bases, formation_bases),
    "until": (ex.check_until_robustness, until_robustness),
    "hermite": (ex.check_hermite_basis, hermite_basis),
    "superellipse": (ex.check_superellipse, superellipse),
    "potential": (ex.check_collision_potential, collision_potential),
    "pd": (ex.check_pd_law, payload_pd_law),
    "hold": (ex.check_zero_order_hold, held_target),
}


@pytest.mark.parametrize("name", CASES)
def test_correct_solution_passes(name):
    check, solution = CASES[name]
    result = check(solution)
    assert result.passed, result
    assert result.checks >= 2 and result.messages == ()
    assert "PASSED" in str(result) and 'data-status="passed"' in result._repr_html_()


@pytest.mark.parametrize("name", CASES)
def test_placeholder_is_not_implemented_yet(name):
    result = CASES[name][0](placeholder)
    assert result.status == "not implemented" and not result.passed
    assert "NotImplementedError" in result.messages[0]


@pytest.mark.parametrize(
    "name, wrong, expected",
    [
        ("formation", lambda *a: formation_bases(*a, rotate=False), "yaw is missing"),
        ("formation", lambda *a: formation_bases(*a, centre=False), "centre p_WO_xy is missing"),
        ("formation", lambda *a: formation_bases(*a).T, "expected (3, 2) (transposed?)"),
        ("until", lambda *a: until_robustness(*a, left_from_a=True), "phi1 must hold from t itself"),
        ("until", lambda *a: until_robustness(*a, closed=False), "the window [t + a, t + b] is closed"),
        ("hermite", lambda s: hermite_basis(s, swap23=True), "your h2 looks like the paper's h3"),
        ("hermite", lambda s: hermite_basis(s)[:3], "returned shape (3, 4); expected (4, 4)"),
        ("superellipse", lambda *a: superellipse(*a, power=2), "uses 4th powers"),
        ("potential", lambda *a: collision_potential(*a, weight=False), "the weight w(d) is missing"),
        ("potential", lambda *a: collision_potential(*a, slope_factor=1.0), "slope of your own phi"),
        ("pd", lambda *a: payload_pd_law(*a, ff_sign=0.0), "payload feed-forward J_E^T (0, 0, m g) is missing"),
        ("pd", lambda *a: payload_pd_law(*a, ff_sign=-1.0), "feed-forward J_E^T (0, 0, m g) has the wrong sign"),
        ("pd", lambda *a: payload_pd_law(*a, gravity=False), "gravity compensation g(q) = -CalcGravityGeneralizedForces is missing"),
        ("hold", lambda *a: held_target(*a, side="left"), "the interval [t_k, t_k+1) is closed on the left"),
        ("hold", lambda t, tk, q: np.stack([np.interp(t, tk, c) for c in q.T], axis=1), "that interpolates between targets"),
        ("hold", lambda t, tk, q: q[np.clip(np.searchsorted(tk, t), None, len(tk) - 1)], "must not look into the future"),
    ],
)
def test_mistake_is_named(name, wrong, expected):
    result = CASES[name][0](wrong)
    assert result.status == "failed", result
    assert any(expected in m for m in result.messages), result


def test_wrong_value_says_what_it_should_be():
    result = ex.check_hermite_basis(lambda s: [1 - s, s, 0 * s, 0 * s])
    assert "h0(0.5) should be 0.5 but your function gives 0.5" not in str(result)
    assert any(m.startswith("h0(0.25) should be 0.8438 but your function gives 0.75") for m in result.messages), result


def test_pd_law_payload_sag_is_reported():
    result = ex.check_pd_law(lambda *a: payload_pd_law(*a, ff_sign=0.0))
    assert any("settles" in m and "from q_des" in m for m in result.messages), result


def test_exceptions_none_and_non_functions_become_feedback():
    crash = ex.check_superellipse(lambda b, c, a: b[2])
    assert crash.status == "failed" and "raised IndexError" in crash.messages[0] and "b=" in crash.messages[0]
    none = ex.check_superellipse(lambda b, c, a: None)
    assert "did you forget `return`?" in none.messages[0]
    assert "expected a function" in ex.check_superellipse(3.0).messages[0]


def test_messages_are_capped_and_deterministic():
    wrong = lambda *a: until_robustness(*a) + 0.1  # noqa: E731
    first, again = ex.check_until_robustness(wrong), ex.check_until_robustness(wrong)
    assert first == again
    assert len(first.messages) == MAX_MESSAGES + 1 and first.messages[-1].startswith("... and ")


def test_until_reference_is_the_library():
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 0.5, 1.5, 2.0], rng.uniform(0, 2, 30)]))
    r1, r2 = rng.normal(size=len(t)), rng.normal(size=len(t))
    assert until_reference(t, r1, r2, 0.5, 1.5) == pytest.approx(until_robustness(t, r1, r2, 0.5, 1.5), abs=1e-12)


def test_command_line_grades_files_and_notebook_cells(tmp_path, capsys):
    good = tmp_path / "good.py"
    good.write_text("import numpy as np\n\ndef superellipse(b, c, a):\n    return float(np.sum(((b - c) / a) ** 4))\n")
    bad = tmp_path / "bad.py"
    bad.write_text("def superellipse(b, c, a):\n    return 0.0\n")
    assert main([str(good)]) == 0
    assert main([str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert "good.py [03 superellipse] PASSED" in out and "bad.py [03 superellipse] NOT YET RIGHT" in out
    nb = tmp_path / "nb.ipynb"
    nb.write_text(
        '{"cells": [{"cell_type": "code", "metadata": {"tags": ["exercise"]}, "source": ["'
        + good.read_text().replace("\n", "\\n")
        + '"]}, {"cell_type": "code", "metadata": {}, "source": ["raise SystemExit"]}]}'
    )
    assert main([str(nb)]) == 0


def test_python_m_mmtrack_exercises_grades_in_a_real_process(tmp_path):
    good = tmp_path / "good.py"
    good.write_text("import numpy as np\n\ndef hermite_basis(s):\n"
                    "    return [2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2, s**3 - 2 * s**2 + s, s**3 - s**2]\n")
    none = tmp_path / "none.py"
    none.write_text("x = 1\n")
    run = subprocess.run([sys.executable, "-m", "mmtrack.exercises", "good.py", "none.py"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 1, run.stderr
    assert "good.py [02 hermite_basis] PASSED" in run.stdout and "none.py: defines none of formation_bases" in run.stdout
    ok = subprocess.run([sys.executable, "-m", "mmtrack.exercises", "good.py"], cwd=tmp_path, capture_output=True, text=True)
    assert ok.returncode == 0 and "Traceback" not in ok.stderr
