"""The runs of steps SNOPT solves, and their cuts into windows of at most `window_steps` steps.

In free space the nominal formation is optimal (zero cost, nothing active), so SNOPT solves only the
runs of steps near obstacles (padded by the steps a base needs to cross the formation), each with its
neighbouring steps fixed: one SNOPT problem over all K steps spends its time on the ~6 K free
directions (measured, paper scenario K = 250: 530 s as one problem, 9 s in windows). A run longer
than `footprint.max_window_steps` is cut at steps whose warm start keeps every row, held fixed
between its windows (a four-passage world's 295-step run: 460 s as one window, 28 s in five). A team
of more than four gets windows shorter in proportion (`window_steps`), no more variables than a team of
four's (five robots, gen-s0-n5-k2-sequence: 118 s in windows of 60 steps, 18 s in windows of 48).
Unicycles the same, their warm start a unicycle plan (`mmtrack.planning.footprint.unicycle`).
"""
from __future__ import annotations

import numpy as np

from mmtrack.planning.footprint.problem import Problem
from mmtrack.planning.footprint.violations import TOL, violations


def windows(pr: Problem, active: list[set[int]], b_warm: np.ndarray, th_warm: np.ndarray | None = None
            ) -> list[tuple[int, int]]:
    """Windows [k_s, k_e] of steps to optimise: obstacles within reach (`active[k]` not empty) or a warm
    start b_warm (K+1, N, 2) (unicycles: with headings th_warm (K+1, N)) that breaks a constraint, padded by
    the steps a base needs to cross the formation, cut by `split_run`."""
    v = violations(pr, b_warm, th_warm)
    # The warm start's worst violation per knot (every kind of row but the step bounds and the final
    # centroid) and per move k-1 -> k.
    knot = np.max([a.reshape(pr.K + 1, -1).max(axis=1, initial=0.0)
                   for kind, a in v.items() if kind not in ("step", "unicycle", "yaw rate", "final centroid")], axis=0)
    move = np.max([v[kind].reshape(pr.K, -1).max(axis=1) for kind in ("step", "unicycle", "yaw rate") if kind in v],
                  axis=0)
    need = np.array([bool(a) for a in active]) | (knot > 0)
    need[1:] |= move > 0
    pad = pr.crossing_steps
    grown = np.zeros(pr.K + 1, bool)
    for k in np.flatnonzero(need):
        grown[max(k - pad, 1): k + pad + 1] = True
    grown[0] = False  # b[0] is fixed (line_passage:init)
    # Where the warm start keeps step k's rows and its step bounds to k - 1 and k + 1: a window may end there.
    kept = knot <= TOL
    kept[1:] &= move <= TOL
    kept[:-1] &= move <= TOL
    return [piece for run in _runs(grown) for piece in split_run(run, kept, window_steps(pr))]


# The team size `footprint.max_window_steps` is set for: a larger team's windows hold as many variables.
_WINDOW_TEAM = 4


def window_steps(pr: Problem) -> int:
    """Steps per SNOPT window: `footprint.max_window_steps`, for N > 4 robots cut to max_window_steps 4 / N (2N
    variables a step; SNOPT's time grows faster than the variables)."""
    steps = pr.params.max_window_steps
    return steps if pr.N <= _WINDOW_TEAM else max(2, steps * _WINDOW_TEAM // pr.N)


def _runs(grown: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [k_s, k_e] of steps 1..K where `grown` (K+1,) is True."""
    K = len(grown) - 1
    runs, k = [], 1
    while k <= K:
        if grown[k]:
            e = k
            while e + 1 <= K and grown[e + 1]:
                e += 1
            runs.append((k, e))
            k = e
        k += 1
    return runs


def split_run(run: tuple[int, int], kept: np.ndarray, max_steps: int) -> list[tuple[int, int]]:
    """A run [k_s, k_e] cut into windows of at most `max_steps` steps, each cut at a step m whose warm
    start keeps its rows and step bounds (`kept[m]`), fixed between the two windows (as in
    `mmtrack.planning.footprint.program.solve_window`, a window's neighbours stay as given); as far into
    the allowed length as such a step is found (not before half of it: no window is cut shorter), else
    the rest of the run is one window."""
    ks, ke = run
    out = []
    while ke - ks + 1 > max_steps:
        cuts = [m for m in range(ks + max_steps // 2, ks + max_steps + 1) if m < ke and kept[m]]
        if not cuts:
            break
        out.append((ks, cuts[-1] - 1))
        ks = cuts[-1] + 1
    return out + [(ks, ke)]
