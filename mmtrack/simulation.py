"""Drake diagrams of the team under the PD + gravity-compensation law, and their simulation."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from mmtrack.control import PdGravityController, add_controlled_team
from mmtrack.panda import Collision, Visual
from mmtrack.scenario import Scenario
from mmtrack.team import Team


@dataclass
class HoldDiagram:
    """A diagram in which the controller holds the team at a fixed q_des."""

    diagram: object
    team: Team
    controller: PdGravityController
    q_des_source: ConstantVectorSource


def build_hold_diagram(
    scenario: Scenario,
    collision: Collision = "mesh",
    visual: Visual = "coarse",
    meshcat=None,
    object_weight_feedforward: bool = False,
) -> HoldDiagram:
    """Plant + controller with q_des held at the consistent initial configuration."""
    builder = DiagramBuilder()
    team, controller = add_controlled_team(
        builder, scenario, object_weight_feedforward, collision=collision, visual=visual
    )
    q0 = team.plant.GetDefaultPositions()[team.q_indices]
    source = builder.AddSystem(ConstantVectorSource(q0))
    builder.Connect(source.get_output_port(), controller.get_input_port(1))
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        MeshcatVisualizer.AddToBuilder(builder, team.scene_graph, meshcat)
    return HoldDiagram(builder.Build(), team, controller, source)


@dataclass
class HoldResult:
    """How still the team holds the object: object drift (m) and the real-time factor."""

    duration_s: float
    object_drift_max_m: float
    object_drift_final_m: float
    real_time_factor: float
    finite: bool


def simulate_hold(scenario: Scenario, duration: float = 2.0, **kwargs) -> HoldResult:
    """Simulate the hold diagram for `duration` s and measure the object's drift from its start."""
    hd = build_hold_diagram(scenario, **kwargs)
    plant = hd.team.plant
    sim = Simulator(hd.diagram)
    ctx = sim.get_mutable_context()
    plant_ctx = plant.GetMyContextFromRoot(ctx)
    p0 = plant.EvalBodyPoseInWorld(plant_ctx, hd.team.object_body).translation().copy()
    sim.Initialize()
    drift = []
    finite = True
    t0 = time.perf_counter()
    for t in np.arange(0.05, duration + 1e-9, 0.05):
        sim.AdvanceTo(t)
        x = plant.GetPositionsAndVelocities(plant_ctx)
        if not np.all(np.isfinite(x)):
            finite = False
            break
        drift.append(np.linalg.norm(plant.EvalBodyPoseInWorld(plant_ctx, hd.team.object_body).translation() - p0))
    wall = time.perf_counter() - t0
    return HoldResult(
        duration_s=duration,
        object_drift_max_m=float(max(drift)) if drift else float("nan"),
        object_drift_final_m=float(drift[-1]) if drift else float("nan"),
        real_time_factor=duration / wall if finite else float("nan"),
        finite=finite,
    )
