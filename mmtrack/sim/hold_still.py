"""The team holding still under eq_passage:control: how far the object drifts, how fast it simulates."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from mmtrack.config.scenario import Scenario
from mmtrack.model.arm_model import Collision, Visual
from mmtrack.model.initial import initial_configuration
from mmtrack.sim.station import Station, make_station


@dataclass
class HoldDiagram:
    """A diagram in which the station holds the team at a fixed q_des."""

    diagram: object
    station: Station
    q_des_source: ConstantVectorSource


def build_hold_diagram(scenario: Scenario, collision: Collision = "mesh", visual: Visual = "coarse", meshcat=None,
                       q0: np.ndarray | None = None) -> HoldDiagram:
    """The station with q_des held at the initial configuration `q0` (default
    `team.initial_configuration(scenario)`)."""
    q0 = initial_configuration(scenario) if q0 is None else q0
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, q0, meshcat=meshcat, collision=collision, visual=visual))
    source = builder.AddSystem(ConstantVectorSource(q0))
    builder.Connect(source.get_output_port(), station.GetInputPort("q_des"))
    return HoldDiagram(builder.Build(), station, source)


@dataclass
class HoldResult:
    """How still the team holds the object: object drift (m) and the real-time factor."""

    duration_s: float
    object_drift_max_m: float
    object_drift_final_m: float
    real_time_factor: float
    finite: bool


def simulate_hold(scenario: Scenario, duration: float = 2.0, meshcat: Meshcat | None = None, **kwargs) -> HoldResult:
    """Simulate the hold diagram for `duration` s and measure the object's drift from its start. With a
    `meshcat`, the hold is drawn there and recorded (10 frames/s, published at the end: what
    `mmtrack.sim.visualization.embedded_scene` embeds); its real-time factor then includes the drawing."""
    hd = build_hold_diagram(scenario, meshcat=meshcat, **kwargs)
    plant, obj = hd.station.plant, hd.station.team.object_body
    sim = Simulator(hd.diagram)
    ApplySimulatorConfig(scenario.simulation.simulator, sim)
    ctx = sim.get_mutable_context()
    hd.station.apply_model_error(ctx)
    plant_ctx = plant.GetMyContextFromRoot(ctx)
    p0 = plant.EvalBodyPoseInWorld(plant_ctx, obj).translation().copy()
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=10.0)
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
        drift.append(np.linalg.norm(plant.EvalBodyPoseInWorld(plant_ctx, obj).translation() - p0))
    wall = time.perf_counter() - t0
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    return HoldResult(
        duration_s=duration,
        object_drift_max_m=float(max(drift)) if drift else float("nan"),
        object_drift_final_m=float(drift[-1]) if drift else float("nan"),
        real_time_factor=duration / wall if finite else float("nan"),
        finite=finite,
    )
