# The paper's world (data/paper.yaml, which documents the format) with differential-drive bases: each base
# drives only along its heading, its tyres resist sideways motion (docs/physics.md, "The differential base"),
# the footprint plans unicycles (footprint.holonomic false, derived from team.base.drive) and the IK keeps
# each base's steps along its heading (ik.lateral_band, ik.yaw_band_deg, steered back onto the plan by
# ik.steer_lookahead, ik.steer_max_deg).
# Today this run succeeds (docs/physics.md, "The differential base"; code of commit 6b1c1a4): robustness 0.166,
# no contact, the largest 1 s sideways drift of a base 4.5 cm (bound 5 cm); the margins are thin (nearest obstacle
# 6 mm). Each base turns the other way round where its arm's joint 1 would wind up to its limit (ik, unwinding).
#
# Format (every scenario file): lengths m, masses kg, times s, angles deg (fields *_deg).
# Unknown keys are errors; omitted optional sections take the defaults documented in
# mmtrack/config/scenario.py.
#
# Note on the workspace: the paper calls it "10 m x 10 m", but its waypoints span
# x in [-7, 8] and y in [-8, 8]; we read it as a half-extent of 10 m, i.e. [-10, 10]^2.
# `format` is the scenario format this file is written in (mmtrack.config.formats; `mmtrack upgrade`
# rewrites a file of an older one).
format: 3
name: paper_differential
seed: 0

workspace: {x: [-10, 10], y: [-10, 10]}

# Obstacles stand on the floor up to `height`: a `box` (centre, size, yaw), a convex `polygon`
# footprint (vertices [x, y], either orientation) or a `cylinder` (centre, radius). Each barrier is
# a row of convex pieces with one gap of 1.6 m: narrower than the team's nominal
# formation (about 1.7 m x 1.9 m), so the team has to reconfigure to pass.
obstacles:
  # Barrier A, square passage (gap y in [6.5, 8.1] at x = -3.5), between start and waypoint 1.
  - {name: square_top,    height: 1.2, box: {center: [-3.5, 8.85], size: [1.5, 1.5]}}
  - {name: square_bottom, height: 1.2, box: {center: [-3.5, 5.75], size: [1.5, 1.5]}}
  - {name: wall_a,        height: 1.2, box: {center: [-3.5, 3.5],  size: [1.5, 3.0]}}
  # Barrier B, triangular passage (tips 1.8 m apart at y = 3.5), between waypoints 1 and 2.
  - {name: triangle_left,  height: 1.2, polygon: [[1.6, 2.6], [3.1, 3.5], [1.6, 4.4]]}
  - {name: triangle_right, height: 1.2, polygon: [[6.4, 2.6], [6.4, 4.4], [4.9, 3.5]]}
  - {name: wall_b_left,    height: 1.2, box: {center: [0.1, 3.5], size: [3.0, 1.8]}}
  - {name: wall_b_right,   height: 1.2, box: {center: [8.1, 3.5], size: [3.4, 1.8]}}
  # Barrier C, trapezoidal passage (gap y in [-6.6, -5.0] at x = 0), between waypoints 3 and 4.
  - {name: trapezoid_top,    height: 1.2, polygon: [[-0.5, -5.0], [0.5, -5.0], [0.9, -3.6], [-0.9, -3.6]]}
  - {name: trapezoid_bottom, height: 1.2, polygon: [[-0.9, -8.0], [0.9, -8.0], [0.5, -6.6], [-0.5, -6.6]]}
  - {name: wall_c_top,       height: 1.2, box: {center: [0.0, -2.35], size: [1.8, 2.5]}}
  - {name: wall_c_bottom,    height: 1.2, box: {center: [0.0, -9.0],  size: [1.8, 2.0]}}
  # One obstacle to go around, between waypoints 5 and 6.
  - {name: roundabout, height: 1.2, box: {center: [-3.5, -0.5], size: [1.4, 1.4], yaw_deg: 20}}

# The carried box: size [x, y, z], mass, centre at the start, yaw.
object: {size: [0.5, 0.5, 0.1], mass: 2.0, start: [-7.5, 6.5, 0.6], yaw_deg: 0}

team:
  n_robots: 3              # 2 to 6
  formation_radius: 0.75   # base centre to object centre (m), nominal formation (rows: to the object's x-axis)
  formation_angle_deg: 0   # bearing of robot 0 in the object frame
  grasp_radius: 0.18       # grasp points on the top face, from the object centre (m)
  base: {radius: 0.3, height: 0.3, mass: 40.0,   # cylinder; the arm is mounted on top
         drive: differential,         # a force along the heading and the yaw's PD; no sideways actuation
         lateral_damping: 3000.0,     # N*s/m: the tyres' sideways force -c (n . v) n
         drive_force_limit: 2000.0,   # N: the drive force along the heading, clipped
         lateral_slip_bound: 0.05}    # m: the largest sideways drift of a base over any 1 s a run may show
  grasp_model: implicit_bushing  # the bushing's gains as implicit SAP constraints; bushing (Drake's
                                 # explicit LinearBushingRollPitchYaw, plant step <= 1.5 ms) or weld (SAP)
  bushing: {translational_stiffness: 1.0e5, translational_damping: 200.0,
            rotational_stiffness: 1.0e3, rotational_damping: 5.0}

# The paper's phi (Section 4.1). `p` is the object centre; `clearance` its signed distance
# to the nearest obstacle; named constants come from `constants`.
task:
  constants: {eps: 0.25}
  horizon: 250
  max_object_speed: 0.35
  formula: |
    G[37,38](norm(p - [0, 8, 0.6]) <= eps)
    & G[87,88](norm(p - [8, -1, 0.6]) <= eps)
    & G[112,113](norm(p - [4, -4, 0.6]) <= eps)
    & G[150,151](norm(p - [-5, -8, 0.6]) <= eps)
    & G[200,201](norm(p - [-7, -1, 0.6]) <= eps)
    & F[220,230](norm(p - [0, 0, 0.6]) <= eps)
    & G[0,250](clearance >= 0.5)

# Stage parameters; every field is optional (defaults in mmtrack/config/scenario.py).
maps2: {max_iterations: 4000, robustness_margin: 0.05, descent_margin: 0.3}   # descend 0.3 m inside each predicate: slack for tracking errors
smoothing: {dt: 0.1, sigma: 10.0}
# The unicycle footprint takes ~25 s on an idle 2-core machine (benchmarks/footprint_scaling.py --unicycle,
# docs/results.md), 80 s with other jobs on it: a budget beyond the default 90 s.
footprint: {n_steps: 250, time_budget_s: 300}
# lateral_band m per update, yaw_band_deg deg; collision_d_safe 0.1 m (default 0.05): a base that slips
# sideways (up to team.base.lateral_slip_bound) cannot sidestep back, so the IK keeps it farther from obstacles.
ik: {rate_hz: 10, max_iterations: 10, lateral_band: 0.002, yaw_band_deg: 20, collision_d_safe: 0.1}
controller: {}
# The Drake simulation in Drake's own config types (field names as in Drake's MultibodyPlantConfig,
# SimulatorConfig and VisualizationConfig; defaults in mmtrack/config/scenario.py).
simulation:
  plant: {time_step: 0.01, discrete_contact_approximation: sap}   # reference: bushing at 0.001
  visualization: {publish_period: 0.1}
