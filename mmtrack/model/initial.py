"""The team's consistent initial configuration q0: the nominal formation with every TCP on its grasp."""
from __future__ import annotations

import math

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import Scenario, ScenarioError
from mmtrack.model.team import X_WO_start, build_team


def initial_configuration(scenario: Scenario, headings: np.ndarray | None = None) -> np.ndarray:
    """The consistent initial configuration q0 (sum of n_q,): the robots' coordinates in the paper's
    order with the bases in the nominal formation around the object's start and every TCP on
    its grasp frame (exact to 1e-6 m, 1e-5 rad). Compute it once and pass it on (`add_team`,
    the station, the IK).

    `headings` (N,) rad, for differential bases (`team.base.drive`; ignored for holonomic ones): the unicycle
    plan's start headings; each base starts on its heading's line, the direction nearest its nominal yaw
    (the bases turned in place before the start, as the plan's free first heading lets them).

    Raises ScenarioError naming `team.formation_radius` when a robot cannot reach its grasp.
    """
    team = build_team(DiagramBuilder(), scenario, "none", "none")
    plant = team.plant
    X_WO = X_WO_start(scenario)
    q = plant.GetDefaultPositions().copy()
    ready = [r.arm.ready() for r in team.robots]  # each arm's posture target, the ready posture
    if headings is not None and scenario.team.base.drive == "differential":
        yaw = np.array([r.q_indices[2] for r in team.robots])
        turn = (np.asarray(headings, float) - q[yaw] + np.pi / 2) % np.pi - np.pi / 2
        q[yaw] += turn
        for r in team.robots:
            ready[r.index][0] -= turn[r.index]  # joint 1 turned back: the arm points where it did
            q[r.q_indices[3:]] = ready[r.index]
    ik = InverseKinematics(plant, with_joint_limits=True)
    prog, qv = ik.prog(), ik.q()
    fixed = np.setdiff1d(np.arange(plant.num_positions()), np.concatenate([r.q_indices[3:] for r in team.robots]))
    prog.AddBoundingBoxConstraint(q[fixed], q[fixed], qv[fixed])
    for r in team.robots:
        X_WG = X_WO @ team.X_OG[r.index]
        ik.AddPositionConstraint(r.E, [0, 0, 0], plant.world_frame(), X_WG.translation(), X_WG.translation())
        ik.AddOrientationConstraint(r.E, RotationMatrix(), plant.world_frame(), X_WG.rotation(), 0.0)
        arm = r.q_indices[3:]
        prog.AddQuadraticErrorCost(np.eye(len(arm)) * 1e-2, ready[r.index], qv[arm])
    guess = q
    for _ in range(2):  # SNOPT may stop short of the tolerance (a mixed team): once more from where it stopped
        prog.SetInitialGuess(qv, guess)
        result = Solve(prog)
        q_sol = guess = result.GetSolution(qv)
        errors = _tcp_errors(team, q_sol)
        if result.is_success() and all(p <= 1e-6 and R <= 1e-5 for p, R in errors):
            break
    for r, (err_p, err_R) in zip(team.robots, errors):
        if not result.is_success() or err_p > 1e-6 or err_R > 1e-5:
            raise ScenarioError(
                "team.formation_radius",
                f"robot {r.index} cannot reach its grasp point from the nominal formation "
                f"(TCP error {err_p * 1000:.1f} mm, {math.degrees(err_R):.1f} deg); "
                "change formation_radius, grasp_radius or base.height",
            )
    return q_sol[team.q_indices]


def _tcp_errors(team, q: np.ndarray) -> list[tuple[float, float]]:
    """Each robot's TCP error from its grasp frame at the plant positions q: position (m), angle (rad)."""
    plant, X_WO = team.plant, X_WO_start(team.scenario)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    out = []
    for r in team.robots:
        X_WE, X_WG = r.E.CalcPoseInWorld(ctx), X_WO @ team.X_OG[r.index]
        out.append((float(np.linalg.norm(X_WE.translation() - X_WG.translation())),
                    X_WE.rotation().inverse().multiply(X_WG.rotation()).ToAngleAxis().angle()))
    return out
