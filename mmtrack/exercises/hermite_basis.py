"""Notebook 02's exercise: the cubic Hermite basis h0..h3 (`mmtrack.smoothing.hermite`)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from mmtrack.exercises.report import Report, call_student, checker, fmt, mistake_hint, student_array


def _hermite_reference(s: np.ndarray) -> np.ndarray:
    """(4, M): h0..h3 at s, read off mmtrack.smoothing's cubic Hermite on one unit segment
    (h_k is the curve whose only non-zero datum is x_j, x_j+1, v_j or v_j+1 = 1)."""
    from mmtrack.smoothing import hermite, sample_trajectory

    x = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    v = np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    return sample_trajectory(hermite(np.array([0.0, 1.0]), x, v), s).T


@checker("cubic Hermite basis h0..h3")
def check_hermite_basis(fn: Callable, report: Report, rng: np.random.Generator) -> None:
    """`fn(s (M,)) -> (h0, h1, h2, h3)`, four arrays like s: the paper's Section 4.1 basis."""
    names = ("h0", "h1", "h2", "h3")

    def values(s: np.ndarray) -> np.ndarray:
        described = f"s={fmt(s)}"
        return student_array(call_student(fn, (s.copy(),), described), (4, len(s)), described)

    checkpoints = np.array([0.0, 1.0, 0.5, 0.25])
    got, want = values(checkpoints), _hermite_reference(checkpoints)
    for i in range(4):
        other = {f"your {names[i]} looks like the paper's {names[j]}: keep the order h0, h1, h2, h3": want[j] for j in range(4) if j != i}
        hint = mistake_hint(got[i], {f"your {names[i]} has the wrong sign": -want[i], **other})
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
