# Six robots carrying a 1.8 m beam (6 kg) through a 1.9 m gap, narrower than the team's nominal width
# (two rows 1.38 m apart, bases 0.3 m in radius: 1.98 m): the rows close in on the beam to pass.
# Same format as data/paper.yaml (which documents it).
format: 3
name: beam
seed: 0
workspace: {x: [-5, 5], y: [-3.5, 3.5]}
obstacles:
  - {name: block_north, height: 1.2, box: {center: [0.0, 2.05], size: [1.0, 2.2]}}
  - {name: block_south, height: 1.2, box: {center: [0.0, -2.05], size: [1.0, 2.2]}}
object: {size: [1.8, 0.4, 0.1], mass: 6.0, start: [-3.2, 0.0, 0.6]}
team:
  n_robots: 6
  formation: rows          # three a side, 0.8 m apart along the beam
  formation_radius: 0.69   # base centre to the beam's axis (m): 0.57 m from its grasp, as in the ring
  grasp_radius: 0.12       # grasp points 0.08 m inside the beam's long edges
task:
  constants: {eps: 0.25}
  horizon: 24
  max_object_speed: 0.35
  formula: |
    G[22,24](norm(p - [3.2, 0, 0.6]) <= eps)
    & G[0,24](clearance >= 0.5)
maps2: {descent_margin: 0.3}
footprint: {n_steps: 48}
