"""The station: the team's physical Drake world in one diagram, built in one place.

In the spirit of Drake's `examples/hardware_sim` and the manipulation course's
`MakeHardwareStation`: `make_station(scenario, q0)` builds, from the scenario's data only, the
plant (`scenario.simulation.plant`, a Drake `MultibodyPlantConfig`) with the robots, the object,
the obstacles and the rigid grasp, the joint PD + gravity-compensation law eq_passage:control
(`mmtrack.sim.control`) wired to it, and optionally the Meshcat view (`scenario.simulation.visualization`,
a Drake `VisualizationConfig`). Everything that simulates the team (the closed loop, the hold
simulation, the control analysis's team studies, the notebooks) uses it and talks to it through
its named ports:

    input  q_des            (N n_q,) desired robot coordinates, robot-major paper order
    output state            the plant's state [q; v]
    output query_object     SceneGraph's QueryObject (signed distances, contacts)
    output contact_results  the plant's ContactResults of the last step
    output actuation        the actuation the plant applied (PD terms included), by actuator index

The scenario's `perturbations` (`mmtrack.sim.perturbations`, all off by default) are built here too:
input disturbances and the object's wrench into the plant's applied-force inputs (the disturbances summed
with a differential team's tyres, `mmtrack.sim.tyres`), the measured state between the plant and the
controller, and the model error (`Station.apply_model_error`, in a context).
"""
from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder
from pydrake.visualization import ApplyVisualizationConfig

from mmtrack.config.scenario import Scenario
from mmtrack.model.arm_model import Collision, Visual
from mmtrack.model.team import Team, add_team
from mmtrack.sim.control import PdGravityController, gains
from mmtrack.sim.perturbations import InputDisturbance, MeasuredState, ObjectWrench, Perturbations
from mmtrack.sim.tyres import TyreForces


class Station(Diagram):
    """The physical team and its controller (see the module docstring for the ports).

    Attributes: `team` (plant handles), `plant`, `scene_graph`, `controller`, `q0` (the initial
    robot coordinates it was built with), `perturbations` (the scenario's, `Perturbations`).
    """

    def __init__(self, scenario: Scenario, q0: np.ndarray, meshcat: Meshcat | None, collision: Collision,
                 visual: Visual):
        super().__init__()
        builder = DiagramBuilder()
        self.q0 = np.asarray(q0, float).copy()
        # The implicit form's PD terms are the plant's own actuator controllers: their gains are set here.
        implicit = scenario.controller.pd_implementation == "implicit"
        pd_gains = gains(scenario.controller, scenario.team) if implicit else None
        self.team: Team = add_team(builder, scenario, self.q0, collision=collision, visual=visual,
                                   plant_config=scenario.simulation.plant, pd_gains=pd_gains)
        self.plant, self.scene_graph = self.team.plant, self.team.scene_graph
        self.perturbations = Perturbations(scenario.perturbations, self.team, scenario.simulation.plant.time_step)
        self.controller = builder.AddSystem(PdGravityController(self.team, scenario.controller,
                                                                measured=self.perturbations.measuring))
        plant, controller = self.plant, self.controller
        forces = []  # sources of the plant's applied generalised forces, summed
        if scenario.team.base.drive == "differential":
            tyres = builder.AddSystem(TyreForces(self.team))
            builder.Connect(plant.get_state_output_port(), tyres.state_port)
            forces.append(tyres.generalized_force_port)
        builder.Connect(self._add_perturbations(builder, forces), controller.state_port)
        _apply_generalized_forces(builder, plant, forces)
        builder.Connect(controller.actuation_port, plant.get_actuation_input_port())
        for r, port in zip(self.team.robots, controller.desired_state_ports):
            builder.Connect(port, plant.get_desired_state_input_port(r.model))
        builder.ExportInput(controller.q_des_port, "q_des")
        builder.ExportOutput(plant.get_state_output_port(), "state")
        builder.ExportOutput(self.scene_graph.get_query_output_port(), "query_object")
        builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
        builder.ExportOutput(plant.get_net_actuation_output_port(), "actuation")
        if meshcat is not None:
            # Drake's visualization also publishes LCM messages: to an in-memory bus, so nothing
            # leaves the process. The publishers keep a pointer to it: it lives as long as the station.
            self._lcm = DrakeLcm("memq://")
            ApplyVisualizationConfig(scenario.simulation.visualization, builder, plant=plant,
                                     scene_graph=self.scene_graph, meshcat=meshcat, lcm=self._lcm)
        builder.BuildInto(self)
        self.set_name("station")

    def _add_perturbations(self, builder: DiagramBuilder, forces: list[OutputPort]) -> OutputPort:
        """The physical perturbations that are on (`mmtrack.sim.perturbations`): w(t) appended to `forces` (the
        plant's applied generalised forces), the object's wrench into its applied spatial forces, the reading
        between the plant's state and the controller. Returns the state the controller reads."""
        plant, p = self.plant, self.perturbations
        if p.disturbance is not None:
            w = builder.AddSystem(InputDisturbance(p))
            forces.append(w.generalized_force_port)
        if p.wrench_on:
            wrench = builder.AddSystem(ObjectWrench(p))
            builder.Connect(wrench.spatial_forces_port, plant.get_applied_spatial_force_input_port())
        if not p.measuring:
            return plant.get_state_output_port()
        sensor = builder.AddSystem(MeasuredState(p))
        builder.Connect(plant.get_state_output_port(), sensor.true_state_port)
        if self.controller.measurement_error_port is not None:
            builder.Connect(sensor.error_port, self.controller.measurement_error_port)
        return sensor.state_port

    def apply_model_error(self, context: Context) -> None:
        """The scenario's model error (`perturbations.model_error`) in the plant's parameters of `context`
        (the root context of a diagram holding this station); nothing when it is off. The closed loop
        applies it to the context it simulates."""
        if self.perturbations.model_error:
            self.perturbations.apply_model_error(self.plant.GetMyMutableContextFromRoot(context))


def _apply_generalized_forces(builder: DiagramBuilder, plant, forces: list[OutputPort]) -> None:
    """The sum of `forces` (each (nv,)) into the plant's applied generalised force input (left alone: none)."""
    port = plant.get_applied_generalized_force_input_port()
    if len(forces) == 1:
        builder.Connect(forces[0], port)
    elif forces:
        total = builder.AddSystem(Adder(len(forces), plant.num_velocities()))
        for i, f in enumerate(forces):
            builder.Connect(f, total.get_input_port(i))
        builder.Connect(total.get_output_port(), port)


def make_station(scenario: Scenario, q0: np.ndarray, *, meshcat: Meshcat | None = None,
                 collision: Collision = "mesh", visual: Visual | None = None) -> Station:
    """The station of `scenario` at the initial robot coordinates `q0` (N n_q,; see
    `mmtrack.model.initial.initial_configuration`). `collision` picks the robots' collision geometry
    (the full meshes' convex hulls by default); `visual` defaults to the coarse meshes when a
    `meshcat` is given, else none."""
    if visual is None:
        visual = "coarse" if meshcat is not None else "none"
    return Station(scenario, q0, meshcat, collision, visual)
