"""Scenario files: YAML loaded into typed, validated, frozen dataclasses.

A scenario describes the world (workspace, obstacles), the object, the team of mobile
manipulators (Pandas by default), the STL task and every stage's parameters. `data/paper.yaml` is the paper's world
and documents the format field by field. All lengths are metres, masses kg, times s,
angles in degrees where the field name ends in `_deg`.

`load_scenario(path)` raises `ScenarioError` whose message is one line naming the field
(a dotted path such as `team.n_robots` or `obstacles[2].polygon`) and the reason.
"""
from __future__ import annotations

import copy
import copyreg
import math
import re
from dataclasses import field
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Callable, Literal

import numpy as np
import yaml
from pydantic import BeforeValidator, ConfigDict, Field, PlainSerializer, TypeAdapter, ValidationError, model_validator
from pydantic.dataclasses import dataclass
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig
from pydrake.visualization import VisualizationConfig

from mmtrack.config.errors import ScenarioError
from mmtrack.config.formats import check_moves, upgrade
from mmtrack.config.notebook import scenario_path, shipped_scenarios
from mmtrack.core import layout
from mmtrack.core.atomic import atomic_file
from mmtrack.core.layout import Layout
from mmtrack.core.shapes import FIELDS_CONFIG, SHAPES, ObstacleClearance, ObstacleShape
from mmtrack.core.shapes import BoxShape as BoxShape  # an obstacle's `box`, built by scenarios in code

_STRICT = FIELDS_CONFIG

# The default physics: the grasp bushing's gains as implicit SAP constraints at a 10 ms plant step.
# The reference it was checked against (benchmarks/physics_speed.py): Drake's explicit bushing at 1 ms.
DEFAULT_TIME_STEP = 1.0e-2  # s
REFERENCE_PHYSICS = {"team.grasp_model": "bushing", "simulation.plant.time_step": 1.0e-3}
# The arm models `team.arm` may name: the keys of mmtrack.model.arms.ARMS (tests/test_arms.py checks).
ARM_NAMES = ("panda", "ur5")


@dataclass(config=_STRICT)
class Workspace:
    """Rectangular floor area [x_min, x_max] x [y_min, y_max] (m)."""

    x: tuple[float, float]
    y: tuple[float, float]

    @model_validator(mode="after")
    def _ordered(self):
        for name, (lo, hi) in (("x", self.x), ("y", self.y)):
            if not hi > lo:
                raise ValueError(f"{name}: upper bound must exceed lower bound")
        return self


def _shape_fields(cls: type) -> type:
    """Give the obstacle class one optional field per obstacle shape (`mmtrack.core.shapes.SHAPES`),
    named by its YAML key and typed by its schema."""
    for kind, shape in SHAPES.items():
        cls.__annotations__[kind] = shape.field_type() | None
        setattr(cls, kind, None)
    return cls


@dataclass(config=_STRICT)
@_shape_fields
class Obstacle:
    """A static obstacle standing on the floor up to `height` (m), of exactly one shape given under its
    key: `box` (`BoxShape`), `polygon` (a convex footprint, `PolygonShape`) or `cylinder`
    (`CylinderShape`); see `mmtrack.core.shapes`."""

    name: str
    height: float = Field(gt=0)

    @model_validator(mode="after")
    def _one_shape(self):
        if sum(getattr(self, kind) is not None for kind in SHAPES) != 1:
            keys = [f"`{kind}`" for kind in SHAPES]
            raise ValueError(f"give exactly one of {', '.join(keys[:-1])} or {keys[-1]}")
        return self

    @cached_property
    def shape(self) -> ObstacleShape:
        """The obstacle's shape (floor geometry, world frame)."""
        kind = next(k for k in SHAPES if getattr(self, k) is not None)
        return SHAPES[kind].from_field(getattr(self, kind))

    @property
    def footprint(self) -> np.ndarray:
        """Counter-clockwise convex floor polygon (M, 2), world frame, containing the obstacle's floor section."""
        return self.shape.footprint()

    def signed_distance(self, p_W: np.ndarray) -> np.ndarray:
        """Signed distance (m) from world points (..., 3) to this obstacle; negative inside."""
        return self.shape.signed_distance(p_W, self.height)


@dataclass(config=_STRICT)
class ObjectSpec:
    """The carried box: its size (m), mass (kg), and start pose (centre position, yaw)."""

    size: tuple[float, float, float]
    mass: float = Field(gt=0)
    start: tuple[float, float, float] = (0.0, 0.0, 0.6)
    yaw_deg: float = 0.0

    @model_validator(mode="after")
    def _positive(self):
        if min(self.size) <= 0:
            raise ValueError("size: must be positive")
        return self


@dataclass(config=_STRICT)
class BaseSpec:
    """A mobile base: a cylinder of `radius`, `height` (the arm's mount height) and `mass`, driven
    holonomically or as a differential drive (docs/physics.md, "The differential base")."""

    radius: float = Field(default=0.3, gt=0)
    height: float = Field(default=0.3, gt=0)
    mass: float = Field(default=40.0, gt=0)
    # holonomic: the base's x, y and yaw each have a PD actuator. differential: only a force along the
    # heading (the PD law's component along it, mmtrack.sim.control) and the yaw's PD; tyres resist lateral
    # motion (mmtrack.sim.tyres). A differential team's footprint plans unicycles (footprint.holonomic false).
    drive: Literal["holonomic", "differential"] = "holonomic"
    # Differential: the tyres' lateral force -c (n . v) n, v the base's velocity and n its lateral unit vector.
    # Explicit in the plant's step: c * time_step must stay below the base's mass (checked).
    lateral_damping: float = Field(default=3000.0, gt=0)
    # Differential: the drive force along the heading is clipped to this magnitude.
    drive_force_limit: float = Field(default=2000.0, gt=0)
    # Differential: the lateral slip a run may show, the largest sideways displacement of a base over any
    # 1 s (summary.json lateral_slip.max_drift_m); more fails the run.
    lateral_slip_bound: float = Field(default=0.05, gt=0)


@dataclass(config=_STRICT)
class BushingSpec:
    """Rigid-grasp bushing (LinearBushingRollPitchYaw) gains: N/m, N*s/m, N*m/rad, N*m*s/rad."""

    translational_stiffness: float = Field(default=1.0e5, gt=0)
    translational_damping: float = Field(default=200.0, ge=0)
    rotational_stiffness: float = Field(default=1.0e3, gt=0)
    rotational_damping: float = Field(default=5.0, ge=0)


@dataclass(config=_STRICT)
class RobotSpec:
    """One robot of `team.robots`."""

    arm: str | None = None  # its arm model, one of ARM_NAMES; null: `team.arm`

    @model_validator(mode="after")
    def _known_arm(self):
        if self.arm is not None and self.arm not in ARM_NAMES:
            raise ValueError(f"arm: unknown arm {self.arm!r}; known: {', '.join(ARM_NAMES)}")
        return self


@dataclass(config=_STRICT)
class TeamSpec:
    """N mobile manipulators (the arm of `arm` on a mobile base) around the object (`mmtrack.model.formation`).

    `formation: ring`: robot i's base starts at `formation_radius` from the object centre, at bearing
    `formation_angle_deg + 360 i / N`; its hand grasps the object's top face at `grasp_radius` from the
    centre on the same bearing, pointing down. `formation: rows` (a beam for five or six): the robots
    stand in two rows along the object's x-axis, ceil(N/2) on its +y side and the rest on its -y side,
    `row_spacing` apart along x (the -y row staggered half a spacing when it is the shorter), each base
    `formation_radius` and its grasp `grasp_radius` from the object's x-axis, facing the object.
    """

    n_robots: int = Field(ge=2, le=6)
    # Every robot's arm: a model of mmtrack.model.arms (its file, joints, limits, postures, grasp frames,
    # collision groups, default gains, reach band).
    arm: str = "panda"
    # Per robot (n_robots entries, robot order), e.g. [{arm: panda}, {arm: panda}, {arm: ur5}]; null: every
    # robot carries `arm`.
    robots: list[RobotSpec] | None = None
    formation: Literal["ring", "rows"] = "ring"
    formation_radius: float = Field(default=0.8, gt=0)
    formation_angle_deg: float = 0.0
    grasp_radius: float = Field(default=0.18, ge=0)
    row_spacing: float = Field(default=0.8, gt=0)  # m along the object's x-axis between neighbours of a row
    base: BaseSpec = field(default_factory=BaseSpec)
    grasp_model: Literal["implicit_bushing", "bushing", "weld"] = "implicit_bushing"
    bushing: BushingSpec = field(default_factory=BushingSpec)

    @model_validator(mode="after")
    def _known_arm(self):
        if self.arm not in ARM_NAMES:
            raise ValueError(f"arm: unknown arm {self.arm!r}; known: {', '.join(ARM_NAMES)}")
        if self.robots is not None and len(self.robots) != self.n_robots:
            raise ValueError(f"robots: {len(self.robots)} entries for the team's {self.n_robots} robots (n_robots)")
        return self

    def arm_names(self) -> list[str]:
        """Each robot's arm model name, robot order."""
        return [r.arm or self.arm for r in self.robots] if self.robots is not None else [self.arm] * self.n_robots


@dataclass(config=_STRICT)
class TaskSpec:
    """The STL task on the object's centre position, as text (see `mmtrack.task.stl`)."""

    formula: str
    constants: dict[str, float] = field(default_factory=dict)
    horizon: float = Field(default=250.0, gt=0)
    max_object_speed: float = Field(default=0.4, gt=0)


@dataclass(config=_STRICT)
class Maps2Params:
    """MAPS^2 object planner (paper Section 3.1; `mmtrack.planning.maps2`)."""

    # The budget: at most this many iterations, one sampled time each.
    max_iterations: int = Field(default=4000, gt=0)
    # Robustness (m) a sample's active predicates must reach to count as met; planning stops once phi's exceeds it.
    robustness_margin: float = Field(default=0.05, ge=0)
    # Descent step x - step_size * grad h (h the squared hinge, m^2; its gradient in m): dimensionless.
    step_size: float = Field(default=0.5, gt=0)
    # Path length (m) between the points at which each new segment is checked against the G tasks.
    clearance_check_step: float = Field(default=0.05, gt=0)
    # Each new sample descends until its active predicates reach this value (m, above the margin).
    descent_margin: float = Field(default=0.1, ge=0)
    # At most this many projected descent steps per sample.
    descent_steps: int = Field(default=20, gt=0)
    # Grid (s) on which the anytime loop evaluates the robustness of its piecewise-linear trajectory.
    robustness_dt: float = Field(default=0.1, gt=0)
    # G windows over predicates are planned this much (s) wider on each side, so smoothing keeps them.
    window_padding: float = Field(default=1.0, ge=0)
    # A run that has not improved its robustness for this many iterations restarts from scratch.
    restart_after: int = Field(default=300, gt=0)
    # A choice (an `|`'s branch, an F's or U's offset) is re-drawn after the tasks behind it fail
    # this many descents in a row.
    redraw_after: int = Field(default=5, gt=0)


@dataclass(config=_STRICT)
class SmoothingParams:
    """Spline + Gaussian + cubic Hermite smoothing (paper Section 3.1)."""

    dt: float = Field(default=0.1, gt=0)
    sigma: float = Field(default=10.0, gt=0)
    # Grid (s) on which phi's robustness is recomputed on the smoothed trajectory.
    robustness_dt: float = Field(default=0.02, gt=0)
    # MAPS^2 samples farther apart (s) are subdivided along their segment before the spline.
    max_sample_gap: float = Field(default=1.0, gt=0)


@dataclass(config=_STRICT)
class FootprintParams:
    """Footprint planner, problem eq_passage:opt (paper Section 3.2)."""

    n_steps: int = Field(default=250, gt=1)
    pair_weight: float = Field(default=1.0, gt=0)
    centroid_tolerance: float = Field(default=0.05, gt=0)
    max_base_speed: float = Field(default=0.5, gt=0)  # m/s per axis: the step bound eta = max_base_speed * T / K
    height_tolerance: float = Field(default=0.25, gt=0)
    kappa: float = Field(default=0.5, ge=0)
    superellipse_exponent: int = Field(default=4, ge=2)
    # An obstacle prism longer than this times its width gets several super-ellipses, one per piece cut across
    # its long axis (mmtrack.core.shapes.polygon.fit_superellipses): one super-ellipse bulges past a long
    # wall's end, where the gap is (1 m thick: 0.07 m at 2 m long, 0.12 m at 3 m, 0.33 m at 6 m). 2.5 leaves
    # the paper's walls and the generated worlds' pieces (aspect <= 2) one each. A large value: the paper's one.
    superellipse_max_aspect: float = Field(default=2.5, ge=1)
    obstacle_margin: float = Field(default=0.05, ge=0)
    min_base_distance: float = Field(default=0.7, gt=0)
    holonomic: bool = True
    max_yaw_rate_deg: float = Field(default=45.0, gt=0)  # nonholonomic bases: |theta[k+1] - theta[k]| <= rate * T / K
    # SNOPT's major optimality tolerance on unicycle windows (holonomic ones keep SNOPT's 1e-6): the plan stays
    # feasible to 1e-6, only the formation cost (12a) is less polished; quick.yaml's footprint 21 s -> 1.6 s at
    # 1e-3 (benchmarks/footprint_scaling.py --unicycle).
    unicycle_optimality_tolerance: float = Field(default=1e-3, gt=0)
    # What anchors the bases to the object (mmtrack.planning.footprint): `paper` is eq_passage:opt as written,
    # the centroid within centroid_tolerance of the object (line_passage:centroid); `reach` replaces
    # that row by the reach band measured on each arm (mmtrack.model.reach, benchmarks/reach_band.py):
    # each base within reach_max of its grasp point and at least reach_object_distance from the
    # object centre (the arm does not reach over the object, the base is not under it).
    formulation: Literal["paper", "reach"] = "reach"
    # m, for every robot; each robot's band is the tighter of this and its arm model's (`ArmModel.reach_max`,
    # `reach_object_distance`; the defaults are the Panda's, the UR5's is 0.62, 0.60).
    reach_max: float = Field(default=0.70, gt=0)
    reach_object_distance: float = Field(default=0.55, ge=0)
    # Footprint-aware re-planning (mmtrack.planning.plan.plan_offline): at most max_replans re-plans of the
    # object, each asking replan_clearance_step m more clearance from the obstacle the bases could not pass.
    max_replans: int = Field(default=3, ge=0)
    replan_clearance_step: float = Field(default=0.3, gt=0)
    # Before those, the object's trajectory adjusted where the bases failed (mmtrack.planning.replan), each
    # strategy at most once per passage, not counted in max_replans: `offset` (across the passage, away from
    # the obstacle named), `pause` (the object still before it while the bases reconfigure), `slower` (the
    # passage at half the pace); [] as before.
    replan_strategies: tuple[Literal["offset", "pause", "slower"], ...] = ("offset", "pause", "slower")
    # Where `formulation` finds no base trajectories along an object trajectory, the planner tries this one
    # on the same trajectory (the paper's has no reach band: its bases may stand farther from the object and
    # file through a gap); `none`: no second try. plan_summary.json names the one that planned; a re-plan of
    # the object follows the fallback's failure, as it would with the fallback formulation alone.
    fallback_formulation: Literal["paper", "reach", "none"] = "paper"
    # CPU seconds of the planning process for the footprint plans and the object's re-plans together,
    # checked between attempts and between SNOPT windows, and SNOPT's own time limit inside a window (CPU
    # time too); past it, planning stops with the passage it failed at (or where it stopped and the narrowest
    # gap ahead). CPU time, so that a world plans or fails alike on a loaded machine; idle, it is the wall clock.
    time_budget_s: float = Field(default=90.0, gt=0)
    # The reach band's warm start (mmtrack.planning.footprint.warm_start.march) walks the team into each
    # passage step by step. Where a step has no arrangement within the step bound, it re-walks from
    # further back towards the arrangement that step needs, at most this many times per step (a count).
    march_retries: int = Field(default=6, ge=0)
    # Re-walks of the march in all (a count); then it goes on with the least violating arrangements and
    # leaves them to SNOPT.
    march_remarches: int = Field(default=24, ge=0)
    # Random starts (a count, seeded by the step) of the search for the arrangement a step needs, drawn
    # around the object after the march's own arrangement failed.
    march_starts: int = Field(default=40, ge=0)
    # Steps per SNOPT window (a count; mmtrack.planning.footprint.windows): a longer run of steps near
    # obstacles is cut at steps whose warm start keeps every row. SNOPT's time grows fast with a window's
    # length (a four-passage world's 295-step run: 460 s as one window, 28 s in five). For a team of N > 4
    # robots, max_window_steps 4 / N: no more variables a window than a team of four's.
    max_window_steps: int = Field(default=60, ge=2)


@dataclass(config=_STRICT)
class IKParams:
    """Online IK, problem eq_passage:ik (paper Section 3.3)."""

    rate_hz: float = Field(default=10.0, gt=0)
    max_iterations: int = Field(default=10, gt=0)
    base_tolerance: float = Field(default=0.25, ge=0)  # nu of line_passage:blim (m)
    # m beyond the band within which the previous bases are held (mmtrack.online.ik_problem.IKProblem.bounds).
    # 0: the paper's band alone, which the reach-band footprint plan lets the IK keep (benchmarks/ik_timing.py).
    base_hold: float = Field(default=0.0, ge=0)
    # m beyond the band within which a base that the previous update left outside *that update's* band is
    # held (a refused update: the team fell behind its plan). Without it the band runs on ahead of the held
    # bases, each warm start is clipped into it off the grasp, and every later update is refused: three
    # robots in a 1.19 m slot froze at t = 13.4 s (benchmarks/narrowest_passage.py). A run whose updates are
    # all accepted never engages it.
    recovery_hold: float = Field(default=0.3, ge=0)
    collision_alpha: float = Field(default=200.0, gt=0)
    collision_d_safe: float = Field(default=0.05, gt=0)
    collision_weight: float = Field(default=1.0, ge=0)
    activation_distance: float = Field(default=1.5, gt=0)
    distance_route: Literal["autodiff", "analytic"] = "analytic"
    # Weights of the posture and object terms (the paper's are 1; see mmtrack.online.ik_problem).
    posture_weight: float = Field(default=1.0, gt=0)
    object_weight: float = Field(default=100.0, gt=0)
    object_tilt_deg: float = Field(default=5.0, ge=0)
    self_collision: bool = True
    # SNOPT "Major step limit" (relative to 1 + ||x - x_origin||, see mmtrack.online.ik)
    snopt_step_limit: float = Field(default=0.02, gt=0)
    # Self-collision pairs: the same potential, sharper and closer (their nominal distances are small).
    self_alpha: float = Field(default=500.0, gt=0)
    self_d_safe: float = Field(default=0.03, gt=0)
    # Acceptance of a solve (else the previous target is returned, flagged).
    grasp_tolerance: float = Field(default=2.0e-3, gt=0)
    object_error_tolerance: float = Field(default=0.1, gt=0)
    max_joint_step: float = Field(default=1.0, gt=0)  # rad or m per update: larger is a jump
    # Differential bases (team.base.drive): each base's displacement between consecutive IK targets stays
    # along its heading, |n . (b - b_prev)| <= lateral_band (m per update, n the lateral unit vector at the
    # mid-step heading of the previous target's yaw and this one's; mmtrack.online.ik_problem).
    lateral_band: float = Field(default=0.002, gt=0)
    # Differential bases: each yaw within this of the plan's heading, either way along it (the base drives
    # backwards too); wide enough that the IK steers a base back towards its plan.
    yaw_band_deg: float = Field(default=20.0, gt=0)
    # Differential bases: the yaw band's centre is the plan's heading turned towards the plan's base position, by
    # atan(n . e / steer_lookahead) for a base e m beside it (n . e), at most steer_max_deg (a pure-pursuit steer,
    # mmtrack.core.unicycle.pursuit_turn), so that a base off its plan drives back onto it; the controller turns
    # each yaw set point the same way towards the IK's base target (mmtrack.sim.control.steering). 0 deg: off.
    steer_lookahead: float = Field(default=0.3, gt=0)
    steer_max_deg: float = Field(default=45.0, ge=0, le=90)
    # The wall-clock wait for an answer of the IK worker process once it is ready (mmtrack.sim.closed_loop
    # .IKPipeline): past it, the worker counts as hung and is replaced.
    worker_timeout_s: float = Field(default=10.0, gt=0)
    # The same for a new worker to be ready (its process spawned, mmtrack imported, its IK built).
    worker_start_timeout_s: float = Field(default=120.0, gt=0)


@dataclass(config=_STRICT)
class ControllerParams:
    """Joint PD + gravity compensation, eq_passage:control (paper Section 3.4).

    Gains per joint group: base (x, y, yaw) and arm (one per joint of the robot's arm). Units N/m, N*s/m for
    the prismatic base joints, N*m/rad, N*m*s/rad for the revolute joints.
    """

    # The law has no velocity feed-forward, so a base moving at v lags by about (kv/kp) v:
    # 0.06 s here (2 cm at the paper's 0.35 m/s), damping ratio ~0.8 with the ~60 kg robot.
    kp_base: tuple[float, float, float] = (40000.0, 40000.0, 6000.0)
    kv_base: tuple[float, float, float] = (2400.0, 2400.0, 600.0)
    # The arm gains: null takes each robot's from its arm model (`ArmModel.kp`, `kv`: the Panda's 6000 .. 200,
    # 150 .. 4); a list overrides them for every robot, one per joint (every arm of the team needs that many).
    kp_arm: tuple[float, ...] | None = None
    kv_arm: tuple[float, ...] | None = None

    # implicit: the K_p, K_v terms are the plant's joint-actuator PD controllers, which SAP
    # integrates implicitly; Drake's InverseDynamics adds g(q). explicit: a Python LeafSystem
    # computes the whole law and the plant holds it over each step. The default gains need `implicit`
    # (even at 1 ms):
    # dt * max eig(M^-1 K_v) reaches ~8 (> 2, unstable) in the Panda's mode where joints 1 and 3
    # align (theta_2 ~ 0), whose inertia is only link 2's.
    pd_implementation: Literal["implicit", "explicit"] = "implicit"
    # Each hand also pushes up with 1/N of the object's weight (not in the paper's law, which
    # leaves the object's weight to sag the grasp; see mmtrack.sim.control).
    object_weight_feedforward: bool = False

    @model_validator(mode="after")
    def _positive(self):
        for name in ("kp_base", "kv_base", "kp_arm", "kv_arm"):
            if min(getattr(self, name) or (), default=1.0) <= 0:
                raise ValueError(f"{name}: gains must be positive")
        return self


@dataclass(config=_STRICT)
class InputDisturbanceParams:
    """Input disturbances w_i(t) of Section 3.4 (M qddot + C qdot + g = tau + w) on every robot's base
    and arm coordinates: one signal `kind` for all, each coordinate bounded by its group's ||w_k||_inf.
    They enter the plant as applied generalised forces, beside the actuation (not clamped by its
    effort limits). `none`, or every bound 0: off."""

    kind: Literal["none", "constant", "sinusoidal", "band_limited"] = "none"
    # The bound of each coordinate: N*m per arm joint, N per base x / y, N*m for the base yaw. `constant`
    # pushes every coordinate at +bound; `sinusoidal` swings between -bound and +bound with phases
    # staggered over the coordinates; `band_limited` is a seeded random signal within [-bound, bound].
    joints: float = Field(default=0.0, ge=0)
    base_xy: float = Field(default=0.0, ge=0)
    base_yaw: float = Field(default=0.0, ge=0)
    # `sinusoidal`: the frequency of every coordinate's sinusoid.
    frequency_hz: float = Field(default=1.0, gt=0)
    # `band_limited`: random knots every 1 / (2 bandwidth_hz) s joined by raised cosines (its spectrum
    # falls off above bandwidth_hz; mmtrack.core.disturbances.BandLimitedDisturbance).
    bandwidth_hz: float = Field(default=2.0, gt=0)

    @model_validator(mode="after")
    def _kind_given(self):
        if self.kind == "none" and max(self.joints, self.base_xy, self.base_yaw) > 0:
            raise ValueError("kind: `none` disturbs nothing: give constant, sinusoidal or band_limited for the bounds")
        return self


@dataclass(config=_STRICT)
class ObjectPushParams:
    """A push on the object: a force and a torque at its centre, world frame, applied over
    [start_s, start_s + duration_s) (the plant steps in it). duration_s 0 or a zero wrench: off."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_s: float = Field(default=0.0, ge=0)
    duration_s: float = Field(default=0.0, ge=0)


@dataclass(config=_STRICT)
class ObjectForceParams:
    """A persistent wrench on the object (a force and a torque at its centre, world frame) over the
    whole run. Zero: off."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(config=_STRICT)
class MeasurementParams:
    """Imperfect sensing of the robots' coordinates the controller reads (not of what the judge reads):
    seeded Gaussian noise, then quantisation, at every plant step. Every field 0: off."""

    # Standard deviations of the noise: rad (m for base x, y) and rad/s (m/s).
    position_std: float = Field(default=0.0, ge=0)
    velocity_std: float = Field(default=0.0, ge=0)
    # Quantisation steps (the reading rounded to a multiple): rad (m) and rad/s (m/s).
    position_step: float = Field(default=0.0, ge=0)
    velocity_step: float = Field(default=0.0, ge=0)


@dataclass(config=_STRICT)
class ModelErrorParams:
    """The simulated plant off its model: masses and inertias scaled by factors in the plant, while
    the controller's gravity compensation keeps the nominal values. Every factor 1: off."""

    # Factors (dimensionless) of the nominal values: the object's mass.
    object_mass_scale: float = Field(default=1.0, gt=0)
    # The object's rotational inertia about its centre.
    object_inertia_scale: float = Field(default=1.0, gt=0)
    # Every body of every robot (base and arm links), inertia scaled with the mass.
    link_mass_scale: float = Field(default=1.0, gt=0)


@dataclass(config=_STRICT)
class TimingParams:
    """Imperfect timing of the IK updates. Both 0: off."""

    # Update k, solved for t_k, reaches the hold at t_k + ik_latency_ms (the plant's next step after it).
    ik_latency_ms: float = Field(default=0.0, ge=0)
    # Each update k >= 1 is lost with this probability (seeded), the previous target held.
    ik_drop_probability: float = Field(default=0.0, ge=0, le=1)


@dataclass(config=_STRICT)
class PerturbationsParams:
    """Disturbances and imperfections of the team's closed loop (Section 3.4's ISS claim put to the
    test; `mmtrack.sim.perturbations`), all off by default. `seed` seeds every random one (each kind
    its own stream): the same seed, the same run."""

    seed: int = Field(default=0, ge=0)
    input_disturbance: InputDisturbanceParams = field(default_factory=InputDisturbanceParams)
    object_push: ObjectPushParams = field(default_factory=ObjectPushParams)
    object_force: ObjectForceParams = field(default_factory=ObjectForceParams)
    measurement: MeasurementParams = field(default_factory=MeasurementParams)
    model_error: ModelErrorParams = field(default_factory=ModelErrorParams)
    timing: TimingParams = field(default_factory=TimingParams)


def _drake_config(schema: type, defaults: Callable[[], Any], choices: dict[str, tuple[str, ...]],
                  check: Callable[[Any], str | None]) -> Any:
    """A pydantic field type holding one of Drake's config structs (`schema`), loaded from a YAML
    mapping by Drake's own loader on top of `defaults()`. Unknown keys, wrong types, a string
    field outside `choices` and `check(config)` (a reason, or None) give one-line errors."""

    def load(value: Any) -> Any:
        if isinstance(value, schema):
            return copy.deepcopy(value)
        if value is None:
            value = {}
        if not isinstance(value, dict):
            raise ValueError(f"must be a mapping of {schema.__name__} fields, got {type(value).__name__}")
        fields = [f.name for f in schema.__fields__]
        for key in value:
            if key not in fields:
                raise ValueError(f"{key}: unknown key (a {schema.__name__} has {', '.join(fields)})")
        for key, options in choices.items():
            if key in value and value[key] not in options:
                raise ValueError(f"{key}: {value[key]!r} is not one of {', '.join(options)}")
        for key in fields:
            if key in value:
                try:
                    yaml_load_typed(schema=schema, data=yaml.safe_dump({key: value[key]}), defaults=schema())
                except (ValueError, RuntimeError) as e:
                    raise ValueError(f"{key}: {str(e).splitlines()[0]}") from None
        config = yaml_load_typed(schema=schema, data=yaml.safe_dump(value), defaults=defaults())
        for key in fields:
            if isinstance(getattr(config, key), float) and not math.isfinite(getattr(config, key)):
                raise ValueError(f"{key}: must be a finite number")
        problem = check(config)
        if problem:
            raise ValueError(problem)
        return config

    return Annotated[schema, BeforeValidator(load), PlainSerializer(lambda c: yaml.safe_load(yaml_dump_typed(c)))]


def _reduce_config(config: Any) -> tuple:
    return _load_config, (type(config), yaml_dump_typed(config))


def _load_config(schema: type, text: str) -> Any:
    return yaml_load_typed(schema=schema, data=text)


for _schema in (MultibodyPlantConfig, SimulatorConfig, VisualizationConfig):
    copyreg.pickle(_schema, _reduce_config)  # Drake's config structs do not pickle; scenarios must (IK worker)


def _plant_defaults() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=DEFAULT_TIME_STEP, discrete_contact_approximation="sap")


def _check_plant(c: MultibodyPlantConfig) -> str | None:
    if not c.time_step > 0:
        return "time_step: must be positive (the grasp needs a discrete plant)"
    if c.discrete_contact_approximation != "sap":
        return ("discrete_contact_approximation: must be 'sap' (the implicit PD actuators and the implicit bushing "
                "or weld grasp need SAP)")
    return None


def _visualization_defaults() -> VisualizationConfig:
    return VisualizationConfig(publish_period=0.1, publish_proximity=False, publish_contacts=False,
                               publish_inertia=False, enable_meshcat_creation=False)


def _check_visualization(c: VisualizationConfig) -> str | None:
    return None if c.publish_period > 0 else "publish_period: must be positive"


def _check_simulator(c: SimulatorConfig) -> str | None:
    for name in ("max_step_size", "accuracy"):
        if not getattr(c, name) > 0:
            return f"{name}: must be positive"
    return None


PlantConfig = _drake_config(MultibodyPlantConfig, _plant_defaults, {
    "contact_model": ("point", "hydroelastic", "hydroelastic_with_fallback"),
    "discrete_contact_approximation": ("tamsi", "sap", "similar", "lagged"),
    "contact_surface_representation": ("triangle", "polygon"),
}, _check_plant)
SimulatorConfigField = _drake_config(SimulatorConfig, SimulatorConfig,
                                     {"integration_scheme": tuple(GetIntegrationSchemes())}, _check_simulator)
VisualizationConfigField = _drake_config(VisualizationConfig, _visualization_defaults, {}, _check_visualization)


@dataclass(config=ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True, allow_inf_nan=False), eq=False)
class SimulationParams:
    """The Drake simulation, in Drake's own config types (their YAML field names; see Drake's docs):

    - `plant`: `MultibodyPlantConfig` of the team's plant (default: discrete, 1 ms, SAP);
    - `simulator`: `SimulatorConfig` (`ApplySimulatorConfig`; the discrete plant needs no integrator);
    - `visualization`: `VisualizationConfig` of the Meshcat view (`ApplyVisualizationConfig`; default:
      illustration geometry every 0.1 s, no proximity geometry, contacts or inertia).
    """

    plant: PlantConfig = field(default_factory=_plant_defaults)
    simulator: SimulatorConfigField = field(default_factory=SimulatorConfig)
    visualization: VisualizationConfigField = field(default_factory=_visualization_defaults)

    def __eq__(self, other: object) -> bool:  # Drake's config structs compare by identity: compare their YAML
        fields = ("plant", "simulator", "visualization")
        return isinstance(other, SimulationParams) and all(
            yaml_dump_typed(getattr(self, f)) == yaml_dump_typed(getattr(other, f)) for f in fields)


@dataclass(config=_STRICT)
class Scenario:
    """A whole scenario file. See `data/paper.yaml` for every field with comments."""

    name: str
    workspace: Workspace
    object: ObjectSpec
    team: TeamSpec
    task: TaskSpec
    obstacles: list[Obstacle] = field(default_factory=list)
    seed: int = 0
    maps2: Maps2Params = field(default_factory=Maps2Params)
    smoothing: SmoothingParams = field(default_factory=SmoothingParams)
    footprint: FootprintParams = field(default_factory=FootprintParams)
    ik: IKParams = field(default_factory=IKParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    simulation: SimulationParams = field(default_factory=SimulationParams)
    perturbations: PerturbationsParams = field(default_factory=PerturbationsParams)

    @model_validator(mode="after")
    def _unicycle_footprint(self):
        if self.team.base.drive == "differential" and self.footprint.holonomic:
            raise ValueError("footprint.holonomic: true plans holonomic bases, but team.base.drive is differential, "
                             "whose bases follow only unicycle plans: set it false or leave it out")
        return self

    @cached_property
    def clearance(self) -> ObstacleClearance:
        """`clearance(p_W (..., 3)) -> (...,)`: signed distance (m) from world points to the nearest
        obstacle, negative inside, inf if none; built once per scenario (the planners call it often)."""
        return ObstacleClearance([o.shape for o in self.obstacles], [o.height for o in self.obstacles])


_ADAPTER = TypeAdapter(Scenario)


def _field_path(loc: tuple[Any, ...]) -> str:
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif part in ("function-after", "tagged-union") or str(part).startswith("function-"):
            continue
        else:
            path += ("." if path else "") + str(part)
    return path or "(top level)"


def scenario_from_dict(data: Any, source: str = "scenario") -> Scenario:
    """Validate a parsed YAML mapping into a Scenario, then check the world's geometry."""
    if not isinstance(data, dict):
        raise ScenarioError("(top level)", f"{source} must be a mapping of fields, got {type(data).__name__}")
    check_moves(data)
    try:
        scenario = _ADAPTER.validate_python(_drive_derived({k: v for k, v in data.items() if k != "format"}))
    except ValidationError as e:
        err = e.errors()[0]
        loc = tuple(err["loc"])
        msg = err["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
            # Validators name a sub-field as "sub: reason"; fold it into the path.
            if ": " in msg and " " not in msg.split(": ", 1)[0]:
                sub, msg = msg.split(": ", 1)
                loc = loc + (sub,)
        if err["type"] in ("extra_forbidden", "unexpected_keyword_argument"):
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "required field is missing"
        raise ScenarioError(_field_path(loc), msg.replace("\n", " ")) from None
    check_world(scenario)
    return scenario


def _drive_derived(data: dict) -> dict:
    """`data` with `footprint.holonomic: false` where the team's bases are differential and the file leaves
    the footprint's kind unsaid (a differential base follows only unicycle plans); a copy when changed."""
    team, footprint = data.get("team"), data.get("footprint") or {}
    base = team.get("base") if isinstance(team, dict) else None
    if not isinstance(base, dict) or base.get("drive") != "differential" or not isinstance(footprint, dict):
        return data
    return data if "holonomic" in footprint else {**data, "footprint": {**footprint, "holonomic": False}}


def upgrade_file(path: str | Path, out: str | Path | None = None) -> list[str]:
    """Rewrite the scenario file `path` (or write it to `out`) in the current format
    (`mmtrack.config.formats`), its comments, order and style kept; the changes made, one line each
    (none: the file is left as it is)."""
    from ruamel.yaml import YAML

    path = Path(path)
    if not path.is_file():
        raise ScenarioError("(file)", f"no scenario file at {path}")
    read_yaml(path)  # the one-line error of malformed YAML
    rt = YAML()  # round-trip
    rt.preserve_quotes = True
    rt.width = 4096  # no re-wrapping of flow mappings
    rt.indent(mapping=2, sequence=4, offset=2)
    data = rt.load(path.read_text())
    if not isinstance(data, dict):
        raise ScenarioError("(top level)", f"{path} must be a mapping of fields, got {type(data).__name__}")
    changes = upgrade(data)
    if changes or out is not None:
        atomic_file(Path(out) if out is not None else path, lambda tmp: rt.dump(data, tmp), force=True)
    return changes


def read_yaml(path: str | Path, what: str = "scenario") -> Any:
    """The parsed YAML of a file (a scenario also by a shipped scenario's name, `scenario_path`);
    ScenarioError `(file)` or `(yaml)` if it is missing or malformed."""
    path = scenario_path(path) if what == "scenario" else Path(path)
    if not path.is_file():
        offer = f" (or a shipped scenario: {', '.join(shipped_scenarios())})" if what == "scenario" else ""
        raise ScenarioError("(file)", f"no {what} file at {path}{offer}")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ScenarioError("(yaml)", f"malformed YAML at {where} of {path}: {problem}") from None


_SEGMENT = re.compile(r"\.?([A-Za-z_]\w*)|\[(\d+)\]")


def value_kind(value: Any) -> str:
    """A YAML value as an error message shows it: its type and (up to 60 characters of) its repr."""
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"[:60]


def set_path(data: dict, path: str, value: Any, where: str = "") -> None:
    """Set the key at dotted `path` (`team.n_robots`, `obstacles[0].height`) in the scenario's YAML
    mapping, creating missing mappings; a ScenarioError at `where` (default `path`) if it cannot."""
    where = where or path
    segments = [(m.group(1), m.group(2)) for m in _SEGMENT.finditer(path)]
    node, here = data, ""
    for depth, (key, index) in enumerate(segments):
        last = depth == len(segments) - 1
        if key is not None:
            if not isinstance(node, dict):
                raise ScenarioError(where, f"{here} is not a mapping (it holds {value_kind(node)})")
            here = f"{here}.{key}" if here else key
            if last:
                node[key] = value
            elif node.get(key) is None:
                node[key] = {}
            node = node[key]
        else:
            i = int(index)
            if not isinstance(node, list) or i >= len(node):
                raise ScenarioError(where, f"{here} has no entry [{i}]")
            here = f"{here}[{i}]"
            if last:
                node[i] = value
            node = node[i]


def scenario_with(data: dict, values: dict[str, Any], source: str = "scenario") -> Scenario:
    """The scenario of the YAML mapping `data` with each dotted path of `values` set (`set_path`;
    `data` itself is left as it is)."""
    data = copy.deepcopy(data)
    for path, value in values.items():
        set_path(data, path, value)
    return scenario_from_dict(data, source=source)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file."""
    return scenario_from_dict(read_yaml(path), source=str(path))


# The largest plant steps measured stable: the bushing grasp at its default 1e5 N/m, 200 N*s/m and
# 1e3 N*m/rad in the quick.yaml closed loop at 1.5 ms (the same outcomes as at 1 ms to 0.3 mm; 2 ms
# diverges in motion although holding still survives it: the plant integrates force elements
# explicitly); the weld (a SAP constraint, implicit) holding still at 10 ms; the implicit bushing
# (SAP distance constraints) in the quick.yaml closed loop at 20 ms (stable, but the grasp stretch
# doubles to 2.4 mm against 1.4 mm at 1-10 ms: the default step is half of it).
BUSHING_MAX_STEP = 1.5e-3  # s
WELD_MAX_STEP = 1.0e-2  # s
IMPLICIT_BUSHING_MAX_STEP = 2.0e-2  # s


# The implicit bushing's two rings of legs (m; mmtrack.model.grasp.bushing_legs). With two distinct rings a_1 < a_2
# the four gains fix each ring's leg stiffness and damping, nonnegative while each rotational /
# translational ratio lies between a_1^2 and a_2^2 (m^2).
IMPLICIT_BUSHING_RINGS = (0.05, 0.2)


def implicit_bushing_gains(b: BushingSpec) -> tuple[np.ndarray, np.ndarray]:
    """Leg stiffness (N/m) and damping (N*s/m) of each ring of `IMPLICIT_BUSHING_RINGS` that give the
    bushing's gains (see `mmtrack.model.grasp.bushing_legs`); a ScenarioError at `team.bushing` if they cannot."""
    a1, a2 = IMPLICIT_BUSHING_RINGS
    A = np.array([[2.0, 2.0], [2 * a1**2, 2 * a2**2]])
    k = np.linalg.solve(A, [b.translational_stiffness, b.rotational_stiffness])
    c = np.linalg.solve(A, [b.translational_damping, b.rotational_damping])
    for name, ok, num, den in (("stiffness", np.all(k > 0), b.rotational_stiffness, b.translational_stiffness),
                               ("damping", np.all(c >= 0), b.rotational_damping, b.translational_damping)):
        if not ok:
            ratio = f"{num / den:.3g} m^2" if den > 0 else "unbounded"
            raise ScenarioError("team.bushing", f"rotational / translational {name} {ratio} must lie in "
                                f"[{a1**2:g}, {a2**2:g}] m^2 for grasp_model implicit_bushing (its legs' rings at "
                                f"{a1:g} and {a2:g} m); grasp_model bushing takes any gains")
    return k, c


def max_time_step(team: TeamSpec) -> float:
    """The largest stable discrete step (s) for the team's grasp: for the bushing, the measured
    BUSHING_MAX_STEP scaled as explicit springs (1 / sqrt(k)) and dampers (1 / c) from the defaults."""
    if team.grasp_model == "weld":
        return WELD_MAX_STEP
    if team.grasp_model == "implicit_bushing":
        return IMPLICIT_BUSHING_MAX_STEP
    b, d = team.bushing, BushingSpec()
    scale = [math.sqrt(d.translational_stiffness / b.translational_stiffness),
             math.sqrt(d.rotational_stiffness / b.rotational_stiffness)]
    scale += [dv / bv for dv, bv in ((d.translational_damping, b.translational_damping),
                                     (d.rotational_damping, b.rotational_damping)) if bv > 0]
    return BUSHING_MAX_STEP * min([1.0] + scale)


def check_world(s: Scenario) -> None:
    """Geometric checks that need the whole scenario: obstacles inside the workspace, object start free."""
    (x0, x1), (y0, y1) = s.workspace.x, s.workspace.y
    names = set()
    for i, obs in enumerate(s.obstacles):
        if obs.name in names:
            raise ScenarioError(f"obstacles[{i}].name", f"duplicate obstacle name {obs.name!r}")
        names.add(obs.name)
        fp = obs.footprint
        if fp[:, 0].min() < x0 or fp[:, 0].max() > x1 or fp[:, 1].min() < y0 or fp[:, 1].max() > y1:
            raise ScenarioError(f"obstacles[{i}]", f"obstacle {obs.name!r} reaches outside the workspace")
    p0 = np.array(s.object.start, float)
    if not (x0 <= p0[0] <= x1 and y0 <= p0[1] <= y1):
        raise ScenarioError("object.start", "object start is outside the workspace")
    for i, obs in enumerate(s.obstacles):
        if obs.signed_distance(p0) <= 0.0:
            raise ScenarioError("object.start", f"object start is inside obstacle {obs.name!r}")
    if p0[2] - 0.5 * s.object.size[2] < 0.0:
        raise ScenarioError("object.start",
                            f"the object's bottom (z = {p0[2] - 0.5 * s.object.size[2]:.3g} m) is below the floor")
    if s.team.grasp_model == "implicit_bushing":
        implicit_bushing_gains(s.team.bushing)
    dt, dt_max = s.simulation.plant.time_step, max_time_step(s.team)
    if dt > dt_max:
        raise ScenarioError("simulation.plant.time_step", f"{dt:g} s exceeds {dt_max:.3g} s, the largest step the "
                            f"{s.team.grasp_model} grasp stays stable with (see mmtrack.config.scenario.max_time_step)")
    c, m = s.team.base.lateral_damping, s.team.base.mass
    if s.team.base.drive == "differential" and c * dt >= m:
        raise ScenarioError("team.base.lateral_damping", f"{c:g} N*s/m times the plant step {dt:g} s must stay below "
                            f"the base's mass {m:g} kg (the tyres' damping is explicit in the step)")
    g = team_layout(s.team).grasp_O
    if np.any(np.abs(g[:, 0]) > 0.5 * s.object.size[0]) or np.any(np.abs(g[:, 1]) > 0.5 * s.object.size[1]):
        field = "team.row_spacing" if s.team.formation == "rows" and np.any(np.abs(g[:, 0]) > 0.5 * s.object.size[0]) \
            else "team.grasp_radius"
        raise ScenarioError(field, "grasp points lie outside the object's top face")


def team_layout(team: TeamSpec) -> Layout:
    """The team's nominal layout in the object frame (`mmtrack.core.layout`)."""
    if team.formation == "rows":
        return layout.rows(team.n_robots, team.formation_radius, team.grasp_radius, team.row_spacing)
    return layout.ring(team.n_robots, team.formation_radius, team.grasp_radius, team.formation_angle_deg)
