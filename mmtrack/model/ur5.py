"""The Universal Robots UR5 arm, offline: example-robot-data's `ur5_joint_limited_robot.urdf` (joints within
±pi) with its meshes converted for Drake (`mmtrack.model.urdf_arm`). `UR5` is its `ArmModel`
(`mmtrack.model.arms.ARMS["ur5"]`).

The URDF's edits: its `world` link and `world_joint` go (the pipeline welds `base_link`, L0, to the mobile
base itself) and so do its `<transmission>`s (the actuators are added with the URDF's effort limits: 150 N*m
for the shoulder and elbow, 28 N*m for the wrists). The TCP E is the URDF's `tool0` (the flange, its z-axis
out of it); the UR5 carries no gripper, so the flange holds the object's top face.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from mmtrack.model import urdf_arm
from mmtrack.model.arm_model import ArmModel, Collision, JointLimits, Visual

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")


def _drop_world_and_transmissions(root: ET.Element) -> None:
    """Without the URDF's own weld to the world (Drake's `world` is the world body) and its transmissions."""
    for el in root.findall("link") + root.findall("joint"):
        if el.get("name") in ("world", "world_joint"):
            root.remove(el)
    for el in root.findall("transmission") + root.findall("gazebo"):
        root.remove(el)


SOURCE = urdf_arm.UrdfArm(name="ur5", description="ur_description", urdf="urdf/ur5_joint_limited_robot.urdf",
                          meshes="meshes/ur5", package="mmtrack_ur5", converter_version=1,
                          edit=_drop_world_and_transmissions)


def add_ur5(plant, model_name: str, collision: Collision = "mesh", visual: Visual = "full"):
    """Add one UR5 to `plant` as model instance `model_name`, actuators on its six joints; `base_link` floats."""
    return urdf_arm.add(SOURCE, JOINTS, plant, model_name, collision, visual)


def joint_limits() -> JointLimits:
    """The URDF's limits of the six joints: position (rad), velocity (rad/s), effort (N*m)."""
    return urdf_arm.joint_limits(SOURCE, JOINTS)


UR5 = ArmModel(
    name="ur5",
    joints=JOINTS,
    base_frame="base_link",
    hand_body="wrist_3_link",
    tcp_frame="tool0",
    # The flange pointing down (the pitch joints 2-4 summing to -pi/2, wrist 2 at -pi/2), E's x-axis forward
    # (wrist 3 = pan - pi/2), tool0 0.57 m in front of L0 and 0.35 m above it: the grasp of the paper's
    # formation (radius 0.75 m, grasp radius 0.18 m) on an object's top face at 0.65 m over a 0.3 m base.
    # Smallest singular value of the TCP Jacobian there 0.22 (Drake's IK for that pose, rounded).
    q_ready=(-0.19, -1.38, 1.57, -math.pi / 2 + 1.38 - 1.57, -math.pi / 2, -0.19 - math.pi / 2),
    R_L0E_ready=((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),  # x forward, z down
    # The fixed joints after wrist_3_joint attach these to the TCP.
    hand_group=("wrist_3_link", "ee_link", "tool0"),
    grasp_contact=("wrist_3_link", "ee_link"),
    add_to_plant=add_ur5,
    prepare=lambda: urdf_arm.prepare(SOURCE),
    read_limits=joint_limits,
)
