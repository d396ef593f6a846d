"""What the pipeline needs of an arm, in one place per model: `ArmModel` (the registry is `mmtrack.model.arms`).

Frames (monogram notation): B the base body of a mobile robot (its centre on the floor), L0 the arm's base
frame (`base_frame`, welded to B at the base's top, `team.base.height` above B, no rotation), E the TCP
(`tcp_frame`). Joint vectors are in the model's joint order θ_1..θ_n (`joints`), the paper's order of a
robot's arm coordinates after its base's x, y, yaw.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

Collision = Literal["mesh", "box", "sphere", "none"]
Visual = Literal["full", "coarse", "none"]


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits in the arm's joint order (n,): position lower and upper (rad), speed (rad/s), effort
    (N*m)."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


@dataclass(frozen=True)
class ArmModel:
    """One arm model: its file and how it is prepared and added, its joints and postures, the frames the
    grasp uses and the collision groups of the IK.

    `add_to_plant(plant, model_name, collision, visual)` adds one arm (actuators on `joints` with the
    effort limits of `limits`, its base frame L0 left floating) and returns its ModelInstanceIndex;
    `prepare()` converts its files into the offline cache once and returns the folder; `read_limits()`
    reads `limits` from the model file (after `prepare`).
    """

    name: str
    joints: tuple[str, ...]  # the actuated joints θ_1..θ_n in the paper's order
    base_frame: str  # L0, welded to the mobile base
    hand_body: str  # the body carrying the TCP
    tcp_frame: str  # E, a body of the model whose frame the grasp holds at G_i
    q_ready: tuple[float, ...]  # rad (n,): a well-conditioned posture, the TCP pointing down in front of the base
    R_L0E_ready: tuple[tuple[float, float, float], ...]  # E's orientation in L0 at q_ready (3 x 3 rows)
    hand_group: tuple[str, ...]  # bodies rigidly attached to E: the grasp fixes them to the object
    grasp_contact: tuple[str, ...]  # bodies touching the object at the grasp: physics ignores those contacts
    # Default gains of eq_passage:control, one per joint: N*m/rad and N*m*s/rad (`controller.kp_arm`, `kv_arm`
    # override them).
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    # The footprint planner's reach band for this arm (m; `footprint.reach_max`, `reach_object_distance` may
    # tighten it): the base within reach_max of its grasp point, at least reach_object_distance from the object
    # centre, inside the set from which the arm holds its grasp (`mmtrack.model.reach`, benchmarks/reach_band.py).
    reach_max: float
    reach_object_distance: float
    add_to_plant: Callable[..., object]
    prepare: Callable[[], Path]
    read_limits: Callable[[], JointLimits]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def limits(self) -> JointLimits:
        """The model file's joint limits (read once by the model's own cache)."""
        return self.read_limits()

    def ready(self) -> np.ndarray:
        """q_ready (n,) rad, a fresh array."""
        return np.array(self.q_ready)

    @property
    def R_L0E(self) -> RotationMatrix:
        """E's orientation in L0 at q_ready (checked against the plant in tests/test_arms.py)."""
        return RotationMatrix(np.array(self.R_L0E_ready))

    def add(self, plant, model_name: str, collision: Collision = "mesh", visual: Visual = "full"):
        """Add one arm to `plant` (not finalised) as model instance `model_name`; returns its index."""
        return self.add_to_plant(plant, model_name, collision, visual)

    def mount(self, plant, model, parent_frame, X_PL0: RigidTransform | None = None) -> None:
        """Weld the arm's base frame L0 to `parent_frame` P at X_PL0 (default identity)."""
        plant.WeldFrames(parent_frame, plant.GetFrameByName(self.base_frame, model),
                         RigidTransform() if X_PL0 is None else X_PL0)

    def joints_of(self, plant, model) -> list:
        """The arm's joints in `plant`'s model instance `model`, in the paper's order."""
        return [plant.GetJointByName(n, model) for n in self.joints]
