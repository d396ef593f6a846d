"""The rigid grasp (the paper's Assumption 1): where each hand holds the object, and the compliant bushing
realised as SAP distance constraints.

Frames: O the object, E_i hand i's TCP (`ArmModel.tcp_frame`), G_i its grasp frame on the object, B the arm's
base frame (L0 of `mmtrack.model.arm_model`, B's axes). `mmtrack.model.team` builds the grasp of
`team.grasp_model` from these.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from mmtrack.config.scenario import IMPLICIT_BUSHING_RINGS, BushingSpec, Scenario, implicit_bushing_gains
from mmtrack.model import formation
from mmtrack.model.arms import arm_models


def grasp_frames(scenario: Scenario) -> list[RigidTransform]:
    """X_OG_i: each hand's TCP pose relative to the object at the grasp, pointing down.

    The orientation is the TCP's at the ready posture with the base facing the object, so
    the consistent initial configuration is near the arm's q_ready.
    """
    p_OG = formation.grasp_points_O(scenario)
    out = []
    for arm, theta, p in zip(arm_models(scenario.team), formation.bearings(scenario), p_OG):
        R_OB = RotationMatrix.MakeZRotation(theta + math.pi)  # base x-axis towards the object
        out.append(RigidTransform(R_OB @ arm.R_L0E, p))
    return out


@dataclass(frozen=True)
class BushingLeg:
    """One compliant SAP distance constraint of `bushing_legs`: from P (hand frame E, m) to Q (grasp
    frame G, m), free length (m), stiffness (N/m), damping (N*s/m)."""

    p_EP: np.ndarray
    p_GQ: np.ndarray
    length: float
    stiffness: float
    damping: float


# m, free length of each leg: short against the rings (a_1 = 0.05 m) so each leg acts along its axis.
LEG_LENGTH = 0.05


def bushing_legs(b: BushingSpec) -> list[BushingLeg]:
    """The bushing's gains as 12 compliant distance constraints, which SAP treats implicitly (the
    explicit `LinearBushingRollPitchYaw` bounds the plant step by its spring and damper rates).
    For each axis pair (j, m) of (x, y), (y, z), (z, x): two legs along e_j at +-a e_m, in two rings
    a_1, a_2 (`scenario.IMPLICIT_BUSHING_RINGS`). To first order in the deflection each pair gives
    translation along e_j and rotation about e_m x e_j, with no coupling by symmetry: stiffness
    diag(2 (k_1 + k_2) I, 2 (k_1 a_1^2 + k_2 a_2^2) I) (translation, rotation), the same for damping;
    the bushing's four gains fix (k_1, k_2) and (c_1, c_2) (`scenario.implicit_bushing_gains`)."""
    k, c = implicit_bushing_gains(b)
    L = LEG_LENGTH
    legs, I3 = [], np.eye(3)
    for j in range(3):
        u, e_m = I3[j], I3[(j + 1) % 3]
        for ring, a in enumerate(IMPLICIT_BUSHING_RINGS):
            for sign in (1.0, -1.0):
                d = sign * a * e_m
                legs.append(BushingLeg(d - 0.5 * L * u, d + 0.5 * L * u, L, float(k[ring]), float(c[ring])))
    return legs
