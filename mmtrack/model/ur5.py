"""The Universal Robots UR5 arm, offline: example-robot-data's `ur5_robot.urdf` (joints within ±2 pi,
the elbow ±pi, as the real arm's; the package's joint-limited variant's ±pi leaves wrist 3 too little room
on one side of q_ready) with its meshes converted for Drake (`mmtrack.model.urdf_arm`). `UR5` is its `ArmModel`
(`mmtrack.model.arms.ARMS["ur5"]`).

The URDF's edits: its `world` link and `world_joint` go (the pipeline welds `base_link`, L0, to the mobile
base itself), so do its massless ROS `base` frame and its `<transmission>`s (the actuators are added with
the URDF's effort limits: 150 N*m for the shoulder and elbow, 28 N*m for the wrists). The UR5 carries a
tool on its flange (`tool0`, its z-axis out of the flange): a box TOOL_LENGTH long, whose far end is the TCP E
(`ur5_tool`), as the Panda's TCP is its fingertips; without it the wrist's links would touch the object.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from mmtrack.model import urdf_arm
from mmtrack.model.arm_model import ArmModel

JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")


TOOL_LENGTH = 0.10  # m from the flange (tool0) to the TCP along tool0's z-axis: a gripper's length, as the Panda's
TOOL_WIDTH = 0.07  # m, the tool's square cross-section
TOOL_MASS = 0.3  # kg


def _edit(root: ET.Element) -> None:
    """Without the URDF's own weld to the world (Drake's `world` is the world body), its massless ROS `base`
    frame (the mobile base's body is `base`) and its transmissions; with a tool on the flange: the link
    `ur5_tool`, its frame the TCP at TOOL_LENGTH along tool0's z-axis, a box between the flange and the TCP."""
    for el in root.findall("link") + root.findall("joint"):
        if el.get("name") in ("world", "world_joint", "base", "base_link-base_fixed_joint"):
            root.remove(el)
    for el in root.findall("transmission") + root.findall("gazebo"):
        root.remove(el)
    w, h = TOOL_WIDTH, TOOL_LENGTH
    inertia = dict(ixx=TOOL_MASS * (w * w + h * h) / 12, iyy=TOOL_MASS * (w * w + h * h) / 12,
                   izz=TOOL_MASS * w * w / 6, ixy=0.0, ixz=0.0, iyz=0.0)
    root.append(ET.fromstring(
        f'<link name="ur5_tool"><inertial><mass value="{TOOL_MASS}"/><origin xyz="0 0 {-h / 2}" rpy="0 0 0"/>'
        f'<inertia {" ".join(f"{k}={chr(34)}{v:.9g}{chr(34)}" for k, v in inertia.items())}/></inertial>'
        f'<collision><origin xyz="0 0 {-h / 2}" rpy="0 0 0"/><geometry><box size="{w} {w} {h}"/></geometry>'
        '</collision></link>'))
    root.append(ET.fromstring(
        f'<joint name="tool0-ur5_tool_fixed_joint" type="fixed"><parent link="tool0"/><child link="ur5_tool"/>'
        f'<origin xyz="0 0 {h}" rpy="0 0 0"/></joint>'))


SOURCE = urdf_arm.UrdfArm(name="ur5", description="ur_description", urdf="urdf/ur5_robot.urdf",
                          meshes="meshes/ur5", package="mmtrack_ur5", converter_version=1,
                          edit=_edit)


UR5 = ArmModel(
    name="ur5",
    joints=JOINTS,
    base_frame="base_link",
    hand_body="wrist_3_link",
    tcp_frame="ur5_tool",
    # The flange pointing down (the pitch joints 2-4 summing to -pi/2, wrist 2 at -pi/2), E's x-axis forward
    # (wrist 3 = pan - pi/2), the TCP 0.57 m in front of L0 and 0.35 m above it: the grasp of the paper's
    # formation (radius 0.75 m, grasp radius 0.18 m) on an object's top face at 0.65 m over a 0.3 m base.
    # Smallest singular value of the TCP Jacobian there 0.2 (Drake's IK for that pose, rounded).
    q_ready=(-0.19, -1.40, 1.33, -math.pi / 2 + 1.40 - 1.33, -math.pi / 2, -0.19 - math.pi / 2),
    R_L0E_ready=((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),  # x forward, z down
    # The fixed joints after wrist_3_joint attach these to the TCP.
    hand_group=("wrist_3_link", "ee_link", "tool0", "ur5_tool"),
    grasp_contact=("ur5_tool",),
    # The Panda's gains by joint role (shoulder and elbow as the Panda's joints 1-4, wrists 1-2 as its 5-6,
    # wrist 3 as its 7): stable with the implicit PD at 1 ms and the object's sag small (tests/test_ur5.py).
    kp=(6000.0, 6000.0, 6000.0, 1500.0, 1500.0, 200.0),
    kv=(150.0, 150.0, 150.0, 15.0, 15.0, 4.0),
    # The Panda's band fails at its corners (the base beside the object, reaching back across it): 40 of 234
    # boundary points of quick.yaml's three robots; this one holds on all of them.
    reach_max=0.62,
    reach_object_distance=0.60,
    # added with actuators on the six joints, `base_link` left floating; the URDF's limits
    **urdf_arm.model_functions(SOURCE, JOINTS),
)
