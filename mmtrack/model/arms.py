"""The arm models (`ArmModel`) by name, as `team.arm` and `team.robots[i].arm` name them, and the sizes of a
robot's coordinates.

A robot's generalised coordinates in the paper's order are q_i = [b_x, b_y, yaw, θ_1..θ_n]: its base's
`BASE_JOINTS` then its arm's joints, n_q = 3 + n (`robot_sizes`). The team's vectors stack them robot by
robot (`robot_slices`).

`python -m mmtrack.model.arms --prepare` converts every arm's meshes into the offline cache (once; `make venv`).
"""
from __future__ import annotations

import argparse

import numpy as np

from mmtrack.config.scenario import Scenario, TeamSpec
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.panda import PANDA
from mmtrack.model.ur5 import UR5

# Its keys are config.scenario.ARM_NAMES (tests/test_arms.py).
ARMS: dict[str, ArmModel] = {arm.name: arm for arm in (PANDA, UR5)}
BASE_JOINTS = ("base_x", "base_y", "base_yaw")  # a mobile base's planar joints: m, m, rad


def arm_models(team: TeamSpec) -> list[ArmModel]:
    """Each robot's ArmModel in robot order (`team.robots[i].arm`, default `team.arm`)."""
    return [ARMS[name] for name in team.arm_names()]


def distinct_arms(team: TeamSpec) -> list[ArmModel]:
    """The team's arm models, each once, in order of first appearance."""
    return list({arm.name: arm for arm in arm_models(team)}.values())


def reach_bands(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's reach band (N,) m, robot order: reach_max and reach_object_distance, the tighter of
    `footprint`'s and its arm model's."""
    p, arms = scenario.footprint, arm_models(scenario.team)
    return (np.array([min(p.reach_max, arm.reach_max) for arm in arms]),
            np.array([max(p.reach_object_distance, arm.reach_object_distance) for arm in arms]))


def robot_size(arm: ArmModel) -> int:
    """A robot's number of coordinates n_q: its base's 3 (`BASE_JOINTS`) and its arm's joints."""
    return len(BASE_JOINTS) + arm.n_joints


def robot_sizes(team: TeamSpec) -> list[int]:
    """Each robot's n_q (`robot_size`), in robot order."""
    return [robot_size(arm) for arm in arm_models(team)]


def robot_slices(team: TeamSpec) -> list[slice]:
    """Robot i's coordinates in the team's stacked vectors (robot-major paper order), from each robot's n_q."""
    ends = np.cumsum(robot_sizes(team))
    return [slice(int(e - n), int(e)) for e, n in zip(ends, robot_sizes(team))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Prepare the offline mesh cache of every arm model.")
    parser.add_argument("--prepare", action="store_true", help="convert every arm's meshes into the cache (once)")
    args = parser.parse_args(argv)
    if args.prepare:
        for arm in ARMS.values():
            print(f"{arm.name} assets: {arm.prepare()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
