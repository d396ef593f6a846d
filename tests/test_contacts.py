"""Contacts at every physics step (mmtrack.sim.contacts): a bump shorter than the judge's 10 Hz
distance samples is caught, with its pair, first time and depth."""
import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import DEFAULT_TIME_STEP, BoxShape, Obstacle
from mmtrack.core.hold import add_held_reference
from mmtrack.evaluation.judge import is_success
from mmtrack.model.initial import initial_configuration
from mmtrack.model.proximity import Proximity
from mmtrack.sim.contacts import ContactMonitor
from mmtrack.sim.station import make_station


@pytest.fixture(scope="module")
def bump_run(quick):
    """quick.yaml with a low box 2 cm behind robot 0's base; the base's target jumps 0.15 m
    towards it for 60 ms (0.22-0.28 s) and back."""
    s = dataclasses.replace(quick, obstacles=quick.obstacles + [
        Obstacle(name="bump", height=0.2, box=BoxShape(center=(-1.33, 0.0), size=(0.2, 0.4)))])
    q0 = initial_configuration(s)

    def target(t: float) -> np.ndarray:
        q = q0.copy()
        if 0.22 <= t < 0.28:
            q[0] += 0.15  # robot 0's base_x
        return q

    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(s, q0))
    held = add_held_reference(builder, target, len(q0), None)
    builder.Connect(held.output_port, station.GetInputPort("q_des"))
    monitor = builder.AddSystem(ContactMonitor(station.team))
    builder.Connect(station.GetOutputPort("contact_results"), monitor.contact_results_port)
    sim = Simulator(builder.Build())
    plant_context = station.plant.GetMyContextFromRoot(sim.get_mutable_context())
    sampled, proximity = [], Proximity(station.team)
    for t in np.arange(0.1, 0.61, 0.1):  # what the 10 Hz judge sees
        sim.AdvanceTo(t)
        sampled.append(proximity.nearest_pairs(plant_context, 1.0)[0].distance)
    return monitor.record(monitor.GetMyContextFromRoot(sim.get_context())), np.array(sampled)


def test_a_contact_between_samples_is_caught(bump_run):
    record, sampled = bump_run
    assert sampled.min() > 0  # the 10 Hz distance series misses it
    c = record.summary()
    assert c["count"] > 0 and c["steps_checked"] >= 0.6 / DEFAULT_TIME_STEP  # every plant step
    assert 0.22 < c["first_time_s"] < 0.3
    assert c["deepest_pair"] == "obstacle_bump | robot0::base"
    assert 0 < c["deepest_penetration_m"] < 0.01
    assert set(c["pairs"]) == {"obstacle_bump | robot0::base"}


def test_a_contact_fails_the_run(bump_run, quick):
    from mmtrack.evaluation.judge import Execution

    record, _ = bump_run
    fields = {f.name: None for f in dataclasses.fields(Execution)}
    clean = Execution(**fields | dict(interrupted=False, stl_robustness_executed=0.1, stl_conjuncts_executed={},
                                      min_obstacle_distance_m=0.05, min_self_distance_m=0.05,
                                      contacts=type(record)().summary(), actuation={}, faults=[]))
    assert is_success(clean) == (True, [])
    ok, why = is_success(dataclasses.replace(clean, contacts=record.summary()))
    assert not ok and "contact" in why[0] and "robot0::base" in why[0]
