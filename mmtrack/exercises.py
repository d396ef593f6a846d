"""Course exercises: one per stage notebook, each with a checker that tests behaviour.

A student writes a function in the notebook's exercise cell; `check_<name>(fn)` calls it on
seeded random inputs and edge cases, compares it with the library (or the paper's formula),
and returns a `CheckResult` that says in plain words what is wrong. A checker never raises on a
wrong answer: a placeholder that raises `NotImplementedError` gives "not implemented yet",
any other exception is reported with the input that caused it.

| notebook | the student writes          | checker                       | compared with                      |
|----------|-----------------------------|-------------------------------|------------------------------------|
| 00       | `formation_bases`           | `check_formation_bases`       | `mmtrack.formation`                |
| 01       | `until_robustness`          | `check_until_robustness`      | `mmtrack.stl` (Until)              |
| 02       | `hermite_basis`             | `check_hermite_basis`         | `mmtrack.smoothing.hermite` (Drake)|
| 03       | `superellipse`              | `check_superellipse`          | `mmtrack.footprint.SuperEllipse`   |
| 04       | `collision_potential`       | `check_collision_potential`   | `mmtrack.collision.Potential`      |
| 05       | `payload_pd_law`            | `check_pd_law`                | `mmtrack.arm` (simulated)          |
| 06       | `held_target`               | `check_zero_order_hold`       | the paper's hold on [t_k, t_k+1)   |

Grading outside the notebook: `python -m mmtrack.exercises FILE...` runs the checkers on the
functions defined in .py files, or in the cells tagged `exercise` of notebooks.
"""
from __future__ import annotations

import argparse
import dataclasses
import html
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np

Status = Literal["passed", "failed", "not implemented"]
MAX_MESSAGES = 5


@dataclass(frozen=True)
class CheckResult:
    """Outcome of a checker: `passed`, and plain-language `messages` saying what is wrong."""

    exercise: str
    status: Status
    messages: tuple[str, ...] = ()
    checks: int = 0  # behaviours tested

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def __bool__(self) -> bool:
        return self.passed

    def headline(self) -> str:
        if self.status == "passed":
            return f"PASSED: {self.exercise} ({self.checks} checks)"
        if self.status == "not implemented":
            return f"NOT IMPLEMENTED YET: {self.exercise}"
        return f"NOT YET RIGHT: {self.exercise}"

    def __str__(self) -> str:
        return "\n".join([self.headline(), *(f"  - {m}" for m in self.messages)])

    __repr__ = __str__

    def _repr_html_(self) -> str:
        colour = {"passed": "#1a7f37", "failed": "#cf222e", "not implemented": "#9a6700"}[self.status]
        items = "".join(f"<li>{html.escape(m)}</li>" for m in self.messages)
        return (
            f'<div class="mmtrack-check" data-status="{self.status}" style="border-left:4px solid {colour};'
            f'padding:4px 10px"><b style="color:{colour}">{html.escape(self.headline())}</b>'
            f"{f'<ul>{items}</ul>' if items else ''}</div>"
        )


class _NotImplemented(Exception):
    """The student's function is still the placeholder."""


class _Stop(Exception):
    """A failure after which further checks make no sense (message in args[0])."""


class _Report:
    """Collects failure messages (at most MAX_MESSAGES, no repeats) and counts checks."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.checks = 0
        self.more = 0

    def fail(self, message: str) -> None:
        if message in self.messages:
            return
        if len(self.messages) < MAX_MESSAGES:
            self.messages.append(message)
        else:
            self.more += 1

    def close(self, what: str, got: Any, want: Any, tol: float = 1e-8, hint: str | None = None) -> bool:
        """Check got == want (relative/absolute tolerance tol); on a miss, say so in words."""
        self.checks += 1
        if np.allclose(got, want, rtol=tol, atol=tol, equal_nan=False):
            return True
        message = f"{what} should be {_fmt(want)} but your function gives {_fmt(got)}"
        self.fail(f"{message} ({hint})" if hint else message)
        return False

    def result(self, exercise: str) -> CheckResult:
        messages = self.messages + ([f"... and {self.more} more problems"] if self.more else [])
        return CheckResult(exercise, "failed" if messages else "passed", tuple(messages), self.checks)


def _fmt(x: Any) -> str:
    """Numbers with 4 significant digits; arrays compactly."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return f"{float(a):.4g}"
    return np.array2string(a, precision=4, separator=", ", suppress_small=True, max_line_width=10**6).replace("\n", "")


def _call(fn: Callable, args: tuple, described: str) -> Any:
    """fn(*args); NotImplementedError means 'not written yet', other exceptions become a message."""
    try:
        return fn(*args)
    except NotImplementedError:
        raise _NotImplemented from None
    except Exception as e:  # noqa: BLE001 - any mistake in student code is feedback, not a crash
        raise _Stop(f"your function raised {type(e).__name__}: {e} (called with {described})") from None


def _array(value: Any, shape: tuple[int, ...], described: str) -> np.ndarray:
    """The student's return value as a float array of `shape`, or a message saying why not."""
    if value is None:
        raise _Stop(f"your function returned None for {described}: did you forget `return`?")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _Stop(f"your function returned {type(value).__name__}, not numbers, for {described}") from None
    if shape == () and a.size == 1:
        a = a.reshape(())
    if a.shape != shape:
        if a.size == math.prod(shape) and a.ndim == len(shape) and shape == a.shape[::-1]:
            raise _Stop(f"your function returned shape {a.shape}; expected {shape} (transposed?) for {described}")
        raise _Stop(f"your function returned shape {a.shape}; expected {shape} for {described}")
    if not np.all(np.isfinite(a)):
        raise _Stop(f"your function returned a NaN or infinity for {described}")
    return a


def _hint(got: np.ndarray, variants: dict[str, np.ndarray], tol: float = 1e-6) -> str | None:
    """The explanation of the first known mistake whose output matches `got`."""
    for hint, value in variants.items():
        if np.shape(value) == np.shape(got) and np.allclose(got, value, rtol=tol, atol=tol):
            return hint
    return None


def _checker(exercise: str) -> Callable:
    """Turn `body(fn, report, rng)` into `check(fn, seed=0) -> CheckResult` that never raises
    on a wrong answer."""

    def decorate(body: Callable[[Callable, _Report, np.random.Generator], None]) -> Callable[..., CheckResult]:
        def check(fn: Callable, seed: int = 0) -> CheckResult:
            if not callable(fn):
                return CheckResult(exercise, "failed", (f"expected a function, got {type(fn).__name__}",))
            report = _Report()
            try:
                body(fn, report, np.random.default_rng(seed))
            except _NotImplemented:
                return CheckResult(
                    exercise, "not implemented", ("replace `raise NotImplementedError` with your code, then run this cell again",)
                )
            except _Stop as stop:
                report.fail(str(stop))
            return report.result(exercise)

        for attr in ("__module__", "__name__", "__qualname__", "__doc__"):  # help(): check(fn, seed) + body's doc
            setattr(check, attr, getattr(body, attr))
        return check

    return decorate


# --------------------------------------------------------------------------- 00: the formation


@_checker("nominal formation: base positions b_i")
def check_formation_bases(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(p_WO_xy (2,), yaw (rad), n_robots, radius (m), theta0 (rad)) -> (N, 2)` world base
    centres: robot i on bearing theta_i = theta0 + 2 pi i / N in the object frame, rotated by yaw."""
    from mmtrack import formation
    from mmtrack.notebook import scenario_path
    from mmtrack.scenario import load_scenario

    base = load_scenario(scenario_path("quick"))
    cases = [(np.zeros(2), 0.0, 3, 1.0, 0.0), (np.array([2.0, -1.0]), 0.0, 2, 0.8, 0.0), (np.zeros(2), np.pi / 2, 2, 1.0, 0.0)]
    cases += [
        (rng.uniform(-5, 5, 2), float(rng.uniform(-np.pi, np.pi)), int(n), float(rng.uniform(0.5, 1.5)), float(rng.uniform(-np.pi, np.pi)))
        for n in rng.integers(2, 5, 10)
    ]
    for p, yaw, n, radius, theta0 in cases:
        team = dataclasses.replace(base.team, n_robots=n, formation_radius=radius, formation_angle_deg=math.degrees(theta0))
        s = dataclasses.replace(base, team=team)
        want = formation.nominal_base_positions(s, p, yaw)
        described = f"p_WO_xy={_fmt(p)}, yaw={yaw:.4g}, n_robots={n}, radius={radius:.4g}, theta0={theta0:.4g}"
        got = _array(_call(fn, (p.copy(), yaw, n, radius, theta0), described), (n, 2), described)
        R = formation.R_WO_yaw(yaw)
        th = theta0 + 2 * np.pi * np.arange(n) / n
        offsets = radius * np.stack([np.cos(th), np.sin(th)], axis=1)
        th_short = theta0 + 2 * np.pi * np.arange(n) / (n - 1)
        offsets_short = radius * np.stack([np.cos(th_short), np.sin(th_short)], axis=1)
        hint = _hint(
            got,
            {
                "the object's yaw is missing: rotate the offsets by R(yaw) before adding the centre": p + offsets,
                "the object centre p_WO_xy is missing: add it to the rotated offsets": offsets @ R.T,
                "the rotation goes the wrong way: use R(yaw) = [[cos, -sin], [sin, cos]] on column vectors": p + offsets @ R,
                "cos and sin are swapped: robot i's offset is radius * (cos theta_i, sin theta_i)": p + offsets[:, ::-1] @ R.T,
                "the bearings must be spread evenly over the circle: theta_i = theta0 + 2 pi i / N": p + offsets_short @ R.T,
            },
        )
        if not report.close(f"for {described}, the bases", got, want, tol=1e-9, hint=hint):
            return


# --------------------------------------------------------------------------- 01: STL until


def _until_variant(
    t: np.ndarray, r1: np.ndarray, r2: np.ndarray, a: float, b: float, left_from_a: bool = False,
    left_to_b: bool = False, closed: bool = True,
) -> float:
    """Known wrong readings of phi1 U[a,b] phi2 at t[0], for hints only (the truth is mmtrack.stl)."""
    eps = 1e-9 * max(1.0, abs(t[-1]))
    lo, hi = (t[0] + a - eps, t[0] + b + eps) if closed else (t[0] + a + eps, t[0] + b - eps)
    best = -np.inf
    for k in np.nonzero((t >= lo) & (t <= hi))[0]:
        start = t[0] + a - eps if left_from_a else t[0]
        end = t[0] + b + eps if left_to_b else t[k] + eps
        best = max(best, min(r2[k], np.min(r1[(t >= start) & (t <= end)])))
    return float(best)


def _until_reference(t: np.ndarray, r1: np.ndarray, r2: np.ndarray, a: float, b: float) -> float:
    """Robustness of phi1 U[a,b] phi2 at t[0] from mmtrack.stl, the signals carried in x and y."""
    from mmtrack import stl

    def channel(i: int) -> stl.Predicate:
        unit = np.eye(3)[i]
        return stl.Predicate(lambda x, _t: x[:, i], lambda x, _t: np.tile(unit, (len(x), 1)), f"rho{i + 1}")

    x = np.stack([r1, r2, np.zeros_like(r1)], axis=1)
    return stl.robustness(stl.Until(a=a, b=b, left=channel(0), right=channel(1)), t, x)


@_checker("robustness of phi1 U[a,b] phi2")
def check_until_robustness(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(t (T,), rho1 (T,), rho2 (T,), a, b) -> float`: the robustness at t[0] of phi1 U[a,b] phi2,
    given the robustness signals rho1 of phi1 and rho2 of phi2 sampled at times t."""
    t = np.arange(11) * 0.125  # 0 .. 1.25 s: exact binary times, samples exactly at the window ends
    ones = np.ones_like(t)
    only = lambda times, yes, no: np.where(np.isin(t, times), yes, no)  # noqa: E731
    a, b = 0.25, 0.75
    named = [
        ("phi1 holds throughout (rho1 = 2) and phi2 everywhere (rho2 = 1)", 2 * ones, ones, a, b),
        ("phi1 fails at t = 0.125 (before the window opens) and phi2 holds everywhere", only([0.125], -1.0, 2.0), ones, a, b),
        ("phi2 holds only after t + b (t >= 0.875)", ones, np.where(t >= 0.875, 1.0, -1.0), a, b),
        ("phi2 holds only before t + a (t <= 0.125)", ones, np.where(t <= 0.125, 1.0, -1.0), a, b),
        ("phi2 holds only at t = 0.25 and phi1 fails later, at t = 0.5", only([0.5], -1.0, 2.0), only([0.25], 1.0, -1.0), a, b),
        ("phi2 holds exactly at t + b = 0.75 and nowhere else", ones, only([0.75], 1.0, -1.0), a, b),
        ("phi2 holds exactly at t + a = 0.25 and nowhere else", ones, only([0.25], 1.0, -1.0), a, b),
        ("the window is a point, [0.5, 0.5]", 3 * ones, np.linspace(-1, 1, len(t)), 0.5, 0.5),
        ("a = 0 and phi2 holds at the start only", ones, only([0.0], 0.5, -1.0), 0.0, 0.5),
    ]
    for text, r1, r2, a_, b_ in named:
        _until_case(fn, report, f"when {text}", t, r1, r2, a_, b_)
    for k in range(20):  # random signals: stop at the first miss, the named cases explain it
        n = int(rng.integers(5, 40))
        tk = np.sort(np.concatenate([[0.0], rng.uniform(0.0, 2.0, n - 1)]))
        a = float(rng.uniform(0, 1.0))
        b = float(rng.uniform(a, 2.0 - 1e-3))
        tk = np.unique(np.concatenate([tk, [a, b, 2.0]]))
        if not _until_case(fn, report, f"for random signals (case {k + 1}, a={a:.3g}, b={b:.3g})", tk,
                           rng.normal(size=len(tk)), rng.normal(size=len(tk)), a, b):
            return


def _until_case(fn: Callable, report: _Report, when: str, t: np.ndarray, r1: np.ndarray, r2: np.ndarray, a: float, b: float) -> bool:
    described = f"t={_fmt(t)}, rho1={_fmt(r1)}, rho2={_fmt(r2)}, a={a:.4g}, b={b:.4g}"
    got = _array(_call(fn, (t.copy(), r1.copy(), r2.copy(), a, b), described), (), described)
    hint = _hint(
        got,
        {
            "phi1 must hold from t itself, not only from t + a": _until_variant(t, r1, r2, a, b, left_from_a=True),
            "phi1 only needs to hold up to the time t' where phi2 holds, not over the whole window": _until_variant(t, r1, r2, a, b, left_to_b=True),
            "the window [t + a, t + b] is closed: include the samples at exactly t + a and t + b": _until_variant(t, r1, r2, a, b, closed=False),
            "phi2 must hold at some t' inside [t + a, t + b]: your answer looks outside the window": _until_variant(t, r1, r2, 0.0, t[-1] - t[0]),
        },
        tol=1e-9,
    )
    return report.close(f"{when}, the robustness", got, _until_reference(t, r1, r2, a, b), tol=1e-9, hint=hint)


# --------------------------------------------------------------------------- 02: Hermite basis


def _hermite_reference(s: np.ndarray) -> np.ndarray:
    """(4, M): h0..h3 at s, read off mmtrack.smoothing's cubic Hermite on one unit segment
    (h_k is the curve whose only non-zero datum is x_j, x_j+1, v_j or v_j+1 = 1)."""
    from mmtrack.smoothing import hermite, sample_trajectory

    x = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    v = np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    return sample_trajectory(hermite(np.array([0.0, 1.0]), x, v), s).T


@_checker("cubic Hermite basis h0..h3")
def check_hermite_basis(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(s (M,)) -> (h0, h1, h2, h3)`, four arrays like s: the paper's Section 4.1 basis."""
    names = ("h0", "h1", "h2", "h3")

    def values(s: np.ndarray) -> np.ndarray:
        described = f"s={_fmt(s)}"
        return _array(_call(fn, (s.copy(),), described), (4, len(s)), described)

    checkpoints = np.array([0.0, 1.0, 0.5, 0.25])
    got, want = values(checkpoints), _hermite_reference(checkpoints)
    for i in range(4):
        other = {f"your {names[i]} looks like the paper's {names[j]}: keep the order h0, h1, h2, h3": want[j] for j in range(4) if j != i}
        hint = _hint(got[i], {f"your {names[i]} has the wrong sign": -want[i], **other})
        for k, s in enumerate(checkpoints):
            if not report.close(f"{names[i]}({s:g})", got[i, k], want[i, k], hint=hint):
                break
    if report.messages:
        return
    h = 1e-5
    slopes = (values(np.array([h, 1.0 + h])) - values(np.array([-h, 1.0 - h]))) / (2 * h)
    want_slopes = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
    for i in range(4):
        for k, s in enumerate((0, 1)):
            report.close(f"the slope of {names[i]} at s = {s}", slopes[i, k], want_slopes[i, k], tol=1e-4,
                         hint="h0, h1 carry the end positions (flat at both ends); h2, h3 carry the end velocities")
    if report.messages:
        return
    s = rng.uniform(0.0, 1.0, 50)
    got, want = values(s), _hermite_reference(s)
    for i in range(4):
        worst = int(np.argmax(np.abs(got[i] - want[i])))
        report.close(f"{names[i]}({s[worst]:.4g})", got[i, worst], want[i, worst])
    report.close("h0(s) + h1(s) (the positions' weights must sum to 1)", got[0] + got[1], np.ones_like(s))


# --------------------------------------------------------------------------- 03: super-ellipse


def _superellipse_reference(b: np.ndarray, center: np.ndarray, a: np.ndarray) -> float:
    """The paper's F_l(b) = ((b_x - c_x)/a_x)^4 + ((b_y - c_y)/a_y)^4, by mmtrack.footprint."""
    from mmtrack.footprint import SuperEllipse

    return float(SuperEllipse("exercise", center, a, 4, 1.0, 0.0, np.zeros((0, 2))).F(b))


@_checker("super-ellipse F_l(b)")
def check_superellipse(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(b (2,), center (2,), a (2,)) -> float`: F_l(b) of the footprint planner's obstacles."""
    c0, a0 = np.array([1.0, -2.0]), np.array([2.0, 0.5])
    cases = [
        ("at the centre c_l", c0, c0, a0),
        ("on the x axis at distance a_x from the centre (the obstacle's edge)", c0 + [a0[0], 0], c0, a0),
        ("on the y axis at distance a_y below the centre", c0 - [0, a0[1]], c0, a0),
        ("at half of a_x from the centre", c0 + [a0[0] / 2, 0], c0, a0),
        ("at the corner (c_x + a_x, c_y + a_y)", c0 + a0, c0, a0),
    ]
    cases += [(f"at a random point (case {k + 1})", rng.uniform(-3, 3, 2) * a + c, c, a)
              for k, (c, a) in enumerate(zip(rng.uniform(-5, 5, (20, 2)), rng.uniform(0.3, 3.0, (20, 2))))]
    for where, b, c, a in cases:
        described = f"b={_fmt(b)}, center={_fmt(c)}, a={_fmt(a)}"
        got = _array(_call(fn, (b.copy(), c.copy(), a.copy()), described), (), described)
        d = (b - c) / a
        hint = _hint(
            got,
            {
                "you used squares: the paper's super-ellipse uses 4th powers, which make its level sets box-like": np.sum(d**2),
                "divide b_x - c_x by a_x and b_y - c_y by a_y: you seem to have swapped a_x and a_y": np.sum(((b - c) / a[::-1]) ** 4),
                "subtract the centre c_l from b before dividing": np.sum((b / a) ** 4),
                "divide by the shape parameters a_l, don't multiply": np.sum(((b - c) * a) ** 4),
                "raise each term to the 4th power separately, then add": np.sum(d) ** 4,
            },
        )
        report.close(f"F_l {where}", got, _superellipse_reference(b, c, a), tol=1e-9, hint=hint)


# --------------------------------------------------------------------------- 04: collision potential


@_checker("collision potential phi(d) and its slope")
def check_collision_potential(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(d (M,), alpha, d_safe, k) -> (phi, dphi_dd)`, arrays like d: the IK's potential
    phi(d) = w(d) exp(-alpha (d - d_safe)^2) with mmtrack.collision's w(d) = k exp(-4 alpha d_safe (d - d_safe))."""
    from mmtrack.collision import Potential

    d_safes = rng.uniform(0.03, 0.2, 8)
    params = [(50.0, 0.1, 1.0), (200.0, 0.05, 10.0)] + [  # alpha d_safe^2 in [0.5, 3]: phi(-d_safe) <= e^12 k
        (float(c / ds**2), float(ds), float(k)) for c, ds, k in zip(rng.uniform(0.5, 3.0, 8), d_safes, rng.uniform(0.1, 100, 8))
    ]
    for alpha, d_safe, k in params:  # stop at the first parameter set that shows a mistake
        pot = Potential(alpha, d_safe, k)
        d = np.concatenate([[d_safe, 0.0, -0.5 * d_safe], rng.uniform(-d_safe, pot.cutoff, 20)])
        got = _potential(fn, d, alpha, d_safe, k)
        phi, slope = pot(d)
        gauss = np.exp(-alpha * (d - d_safe) ** 2)
        hint = _hint(
            got[0],
            {
                "the weight w(d) is missing: phi is w(d) times the Gaussian": gauss,
                "the weight w(d) is missing (phi = k exp(...) peaks at d_safe and pulls close pairs inwards)": k * gauss,
                "w(d) should decrease with d: its exponent is -4 alpha d_safe (d - d_safe)": k * np.exp(4 * alpha * d_safe * (d - d_safe)) * gauss,
            },
        )
        what = f"with alpha={alpha:.4g}, d_safe={d_safe:.4g}, k={k:.4g}"
        if not report.close(f"phi(d_safe) {what}", got[0, 0], phi[0],
                            hint=hint or "at d = d_safe the weight w is k and the Gaussian is 1"):
            return
        worst = int(np.argmax(np.abs(got[0] - phi) / np.maximum(phi, 1e-300)))
        if not report.close(f"phi({d[worst]:.4g}) {what}", got[0, worst], phi[worst], hint=hint):
            return
        h = 1e-7
        fd = (_potential(fn, d + h, alpha, d_safe, k)[0] - _potential(fn, d - h, alpha, d_safe, k)[0]) / (2 * h)
        worst = int(np.argmax(np.abs(got[1] - slope) / np.maximum(np.abs(slope), 1e-300)))
        own_slope = np.allclose(fd, got[1], rtol=1e-4, atol=1e-8 * k)
        if not report.close(f"dphi/dd at d = {d[worst]:.4g} {what}", got[1, worst], slope[worst], tol=1e-7,
                            hint=None if own_slope else "it does not match the slope of your own phi (finite difference): check the chain rule"):
            return


def _potential(fn: Callable, d: np.ndarray, alpha: float, d_safe: float, k: float) -> np.ndarray:
    """(2, M): the student's (phi, dphi/dd) at d."""
    described = f"d={_fmt(d)}, alpha={alpha:.4g}, d_safe={d_safe:.4g}, k={k:.4g}"
    return _array(_call(fn, (d.copy(), alpha, d_safe, k), described), (2, len(d)), described)


# --------------------------------------------------------------------------- 05: a modified PD law


def tcp_jacobian(plant, context) -> np.ndarray:
    """J_E (3, nv): translational Jacobian of the Panda's TCP (0.1034 m along the hand's z) in the
    world frame, for the single-arm plant of `mmtrack.arm` (given to the student)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from mmtrack.panda import HAND_BODY, p_HE

    W = plant.world_frame()
    return plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, plant.GetFrameByName(HAND_BODY), p_HE, W, W)


@dataclass
class _StudentLaw:
    """The student's `fn(plant, context, q_des, kp, kv, payload_kg)` as a `mmtrack.control.ControlLaw`."""

    fn: Callable
    kp: np.ndarray
    kv: np.ndarray
    payload_kg: float

    def __call__(self, plant, context, q_des: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(plant, context, q_des, self.kp, self.kv, self.payload_kg), float)


@_checker("PD + gravity law with a payload feed-forward")
def check_pd_law(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(plant, context, q_des, kp, kv, payload_kg) -> tau (7,)` for the fixed-base Panda of
    `mmtrack.arm`: tau = -K_p (q - q_des) - K_v qdot + g(q) + J_E(q)^T (0, 0, m g), which
    holds a payload of m kg at the TCP with no static error."""
    from mmtrack.arm import make_arm, paper_law
    from mmtrack.notebook import scenario_path
    from mmtrack.scenario import load_scenario

    arm = make_arm(load_scenario(scenario_path("quick")), mobile=False, time_step=1e-3)
    plant, ctx = arm.plant, arm.context
    law = paper_law(arm)
    kp, kv, m = law.kp, law.kv, 2.0
    f = -m * plant.gravity_field().gravity_vector()
    parts = {"P": [], "D": [], "gravity": [], "feed-forward": []}
    got, want = [], []
    for _ in range(12):
        q = arm.q_nominal + rng.uniform(-0.3, 0.3, arm.n)
        v, q_des = rng.uniform(-0.5, 0.5, arm.n), arm.q_nominal + rng.uniform(-0.2, 0.2, arm.n)
        arm.set_state(q, v)
        described = f"q={_fmt(q)}, qdot={_fmt(v)}, q_des={_fmt(q_des)}, payload_kg={m}"
        got.append(_array(_call(fn, (plant, ctx, q_des.copy(), kp.copy(), kv.copy(), m), described), (arm.n,), described))
        arm.set_state(q, v)  # whatever the student did to the context
        pieces = {"P": -kp * (q - q_des), "D": -kv * v, "gravity": -plant.CalcGravityGeneralizedForces(ctx),
                  "feed-forward": tcp_jacobian(plant, ctx).T @ f}
        for name, value in pieces.items():
            parts[name].append(value)
        want.append(sum(pieces.values()))
    got, want = np.concatenate(got), np.concatenate(want)
    report.checks += 1
    if not np.allclose(got, want, rtol=1e-6, atol=1e-6):
        _explain_torques(report, got - want, {k: np.concatenate(v) for k, v in parts.items()})
    _payload_settles(fn, report, arm, law, m, f)


_TERMS = {
    "P": "the P term -K_p (q - q_des)",
    "D": "the D term -K_v qdot",
    "gravity": "the gravity compensation g(q) = -CalcGravityGeneralizedForces",
    "feed-forward": "the payload feed-forward J_E^T (0, 0, m g)",
}


def _explain_torques(report: _Report, error: np.ndarray, parts: dict[str, np.ndarray]) -> None:
    """Explain tau_student - tau_expected as multiples of the law's four terms, or say by how much it is off."""
    A = np.stack(list(parts.values()), axis=1)
    c, *_ = np.linalg.lstsq(A, error, rcond=None)
    if np.linalg.norm(A @ c - error) > 1e-6 * max(1.0, np.linalg.norm(error)):
        report.fail(f"your torques differ from the expected law by up to {np.max(np.abs(error)):.4g} N*m in a way that is not "
                    "just a missing or mis-scaled term: compare each term with the formula")
        return
    for (name, ci) in zip(parts, c):
        if abs(ci) < 1e-6:
            continue
        if abs(ci + 1) < 1e-6:
            report.fail(f"{_TERMS[name]} is missing")
        elif abs(ci + 2) < 1e-6:
            report.fail(f"{_TERMS[name]} has the wrong sign")
        else:
            report.fail(f"{_TERMS[name]} is {1 + ci:.4g} times what it should be")


def _payload_settles(fn: Callable, report: _Report, arm, law, m: float, f: np.ndarray) -> None:
    """Simulate the arm holding the payload (its weight as the constant disturbance -J_E(q_des)^T f):
    the law must settle on q_des; the paper's law would settle at K_p^-1 w."""
    from mmtrack.arm import simulate_arm
    from mmtrack.disturbances import ConstantDisturbance

    arm.set_state(arm.q_nominal, np.zeros(arm.n))
    w = -tcp_jacobian(arm.plant, arm.context).T @ f
    student = _StudentLaw(fn, law.kp, law.kv, m)
    try:
        tr = simulate_arm(arm, student, arm.q_nominal, disturbance=ConstantDisturbance(w), duration=1.0)
    except Exception as e:  # noqa: BLE001 - the student's law inside the simulator
        raise _Stop(f"simulating your law failed: {type(e).__name__}: {e}") from None
    report.checks += 1
    e_final = float(np.linalg.norm(tr.e[-1]))
    if not math.isfinite(e_final) or e_final > 1e-6:
        paper = float(np.linalg.norm(w / law.kp))
        report.fail(f"holding a {m:g} kg payload for 1 s, your law settles {e_final:.3g} rad from q_des; it should settle "
                    f"on q_des (< 1e-6 rad). Without the feed-forward the paper's law settles {paper:.3g} rad away")


# --------------------------------------------------------------------------- 06: the zero-order hold


def held_reference(t: np.ndarray, update_times: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The paper's hold (Section 4.4): q_des(t) = q_des[k] for t in [t_k, t_k+1), the last one after t_K."""
    k = np.searchsorted(update_times, t, side="right") - 1
    return np.asarray(targets, float)[k]


@_checker("zero-order hold of the IK targets")
def check_zero_order_hold(fn: Callable, report: _Report, rng: np.random.Generator) -> None:
    """`fn(t (M,), update_times (K,), targets (K, n)) -> (M, n)`: the target the controller holds at
    each time t >= update_times[0]: the latest update's, q_des[k] on [t_k, t_k+1)."""
    tk = np.array([0.0, 0.25, 0.5, 0.75])  # exact binary times
    qk = np.array([[0.0, 1.0], [1.0, 3.0], [4.0, 2.0], [2.0, 0.0]])
    named = [
        ("exactly at the update times", tk),
        ("between updates", np.array([0.125, 0.375, 0.625, 0.7])),
        ("after the last update", np.array([0.75, 1.0, 10.0])),
    ]
    cases = [(f"{where} (t={_fmt(t)}, update_times={_fmt(tk)})", t, tk, qk) for where, t in named]
    for k in range(10):
        times = np.cumsum(rng.uniform(0.01, 0.2, int(rng.integers(2, 12))))
        t = np.sort(np.concatenate([rng.uniform(times[0], times[-1] + 0.3, 20), times[rng.integers(0, len(times), 3)]]))
        cases.append((f"for random uneven updates (case {k + 1})", t, times, rng.normal(size=(len(times), int(rng.integers(1, 8))))))
    for where, t, times, targets in cases:
        described = f"t={_fmt(t)}, update_times={_fmt(times)}"
        got = _array(_call(fn, (t.copy(), times.copy(), targets.copy()), described), (len(t), targets.shape[1]), described)
        left_open = targets[np.clip(np.searchsorted(times, t, side="left") - 1, 0, None)]
        hint = _hint(
            got,
            {
                "at t = t_k exactly the new target q_des[k] already applies: the interval [t_k, t_k+1) is closed on the left": left_open,
                "that interpolates between targets; a zero-order hold keeps q_des[k] constant until the next update":
                    np.stack([np.interp(t, times, targets[:, j]) for j in range(targets.shape[1])], axis=1),
                "hold the latest update, not the nearest one: the IK's answer for t_k+1 is not known before t_k+1":
                    targets[np.abs(t[:, None] - times[None, :]).argmin(axis=1)],
                "that is the next target q_des[k+1]: the hold must not look into the future":
                    targets[np.clip(np.searchsorted(times, t, side="right"), None, len(times) - 1)],
            },
        )
        if not report.close(f"{where}, the held targets", got, held_reference(t, times, targets), tol=1e-12, hint=hint):
            return


# --------------------------------------------------------------------------- registry and command line


@dataclass(frozen=True)
class Exercise:
    """Which notebook (two-digit prefix) asks for which function, and its checker."""

    notebook: str
    function: str
    check: Callable[[Callable], CheckResult]


EXERCISES = (
    Exercise("00", "formation_bases", check_formation_bases),
    Exercise("01", "until_robustness", check_until_robustness),
    Exercise("02", "hermite_basis", check_hermite_basis),
    Exercise("03", "superellipse", check_superellipse),
    Exercise("04", "collision_potential", check_collision_potential),
    Exercise("05", "payload_pd_law", check_pd_law),
    Exercise("06", "held_target", check_zero_order_hold),
)
EXERCISE_TAG = "exercise"  # cell tag of the students' code cells


def exercise_sources(path: Path) -> str:
    """The code a submission defines: a .py file whole, or a notebook's cells tagged `exercise`."""
    text = Path(path).read_text()
    if Path(path).suffix != ".ipynb":
        return text
    cells = json.loads(text)["cells"]
    return "\n\n".join("".join(c["source"]) for c in cells if EXERCISE_TAG in c.get("metadata", {}).get("tags", []))


def check_file(path: Path) -> list[tuple[Exercise, CheckResult]]:
    """Run the checker of every exercise function that `path` defines."""
    namespace: dict[str, Any] = {"__name__": "submission"}
    exec(compile(exercise_sources(path), str(path), "exec"), namespace)  # noqa: S102 - grading student code
    return [(ex, ex.check(namespace[ex.function])) for ex in EXERCISES if callable(namespace.get(ex.function))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Check students' exercise functions (.py files or notebooks).")
    parser.add_argument("files", nargs="+", type=Path)
    args = parser.parse_args(argv)
    ok = True
    for path in args.files:
        try:
            results = check_file(path)
        except Exception as e:  # noqa: BLE001 - a submission that does not even run
            print(f"{path}: could not run its exercise code: {type(e).__name__}: {e}")
            ok = False
            continue
        if not results:
            print(f"{path}: defines none of {', '.join(ex.function for ex in EXERCISES)}")
            ok = False
        for ex, result in results:
            print(f"{path} [{ex.notebook} {ex.function}] {result}")
            ok &= result.passed
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
