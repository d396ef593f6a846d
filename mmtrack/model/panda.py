"""The Franka Panda arm, offline: example-robot-data's URDF with meshes converted for Drake
(`mmtrack.model.urdf_arm`: the cache, the collision sets, the URDF rewriting).

`PANDA` is the Panda's `ArmModel` (`mmtrack.model.arms.ARMS["panda"]`): everything the pipeline needs of it.
`add_panda()` adds one arm to a MultibodyPlant with the fingers fixed, the URDF's inertias,
position/velocity limits and joint actuators with the URDF effort limits. Collision
geometry is selectable: the full meshes (Drake uses their convex hulls), the paper's
bounding box per link, a sphere set covering each box (for AutoDiff signed distances,
which Drake supports only for pairs with a sphere), or none.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from mmtrack.model import urdf_arm
from mmtrack.model.arm_model import ArmModel, Collision, JointLimits, Visual
from mmtrack.model.urdf_arm import LinkBox

HAND_BODY = "panda_hand"
# Panda TCP: 0.1034 m along the hand's z-axis (franka_description's panda_hand_tcp).
p_HE = np.array([0.0, 0.0, 0.1034])
FINGER_OPENING = 0.02  # m, each finger, fixed
JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


def _fix_fingers(root: ET.Element) -> None:
    """The fingers welded FINGER_OPENING apart."""
    for joint in root.findall("joint"):
        if joint.get("name") not in ("panda_finger_joint1", "panda_finger_joint2"):
            continue
        sign = 1.0 if joint.get("name").endswith("1") else -1.0
        joint.set("type", "fixed")
        origin = joint.find("origin")
        xyz = np.array([float(v) for v in origin.get("xyz").split()]) + [0.0, sign * FINGER_OPENING, 0.0]
        origin.set("xyz", urdf_arm.fmt(xyz))
        for tag in ("axis", "limit", "mimic", "dynamics"):
            for el in joint.findall(tag):
                joint.remove(el)


SOURCE = urdf_arm.UrdfArm(name="panda", description="panda_description", urdf="urdf/panda.urdf", meshes="meshes",
                          package="mmtrack_panda", converter_version=1, edit=_fix_fingers)


def cache_key() -> str:
    return urdf_arm.cache_key(SOURCE)


def prepare_panda(root: Path | None = None) -> Path:
    """Convert the Panda's meshes into the cache once; return the cache folder (atomic, idempotent)."""
    return urdf_arm.prepare(SOURCE, root)


def link_boxes() -> dict[str, LinkBox]:
    """The paper's per-link bounding boxes (link frame), keyed by link name."""
    return urdf_arm.link_boxes(SOURCE)


def panda_urdf(model_name: str, collision: Collision = "mesh", visual: Visual = "full") -> str:
    """URDF text of one Panda with fixed fingers and the chosen collision and visual geometry."""
    return urdf_arm.urdf_text(SOURCE, model_name, collision, visual)


def add_panda(plant, model_name: str, collision: Collision = "mesh", visual: Visual = "full"):
    """Add one Panda (fingers fixed) to `plant` as model instance `model_name`, with actuators.

    Returns the ModelInstanceIndex. The arm's base link `panda_link0` is left floating: weld
    it to a base (see `mmtrack.model.team`). Actuators on panda_joint1..7 carry the URDF's effort
    limits (87 N*m for joints 1-4, 12 N*m for 5-7).
    """
    return urdf_arm.add(SOURCE, JOINTS, plant, model_name, collision, visual)


def joint_limits() -> JointLimits:
    """The URDF's limits of panda_joint1..7: position (rad), velocity (rad/s), effort (N*m)."""
    return urdf_arm.joint_limits(SOURCE, JOINTS)


PANDA = ArmModel(
    name="panda",
    joints=JOINTS,
    base_frame="panda_link0",
    hand_body=HAND_BODY,
    tcp_frame="panda_hand_tcp",
    # Well conditioned, the hand pointing down in front of the base.
    q_ready=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    R_L0E_ready=((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),  # x forward, z down
    # The fixed joints after panda_joint7 attach these to the TCP.
    hand_group=("panda_link7", "panda_link8", "panda_hand", "panda_leftfinger", "panda_rightfinger"),
    grasp_contact=("panda_hand", "panda_leftfinger", "panda_rightfinger"),
    # Stiff enough that the object's weight, which the law does not compensate, sags it by under 1 mm; the
    # wrist damping stays below the explicit-step stability limit at 1 ms.
    kp=(6000.0, 6000.0, 6000.0, 6000.0, 1500.0, 1500.0, 200.0),
    kv=(150.0, 150.0, 150.0, 150.0, 15.0, 15.0, 4.0),
    reach_max=0.70,
    reach_object_distance=0.55,
    add_to_plant=add_panda,
    prepare=prepare_panda,
    read_limits=joint_limits,
)

