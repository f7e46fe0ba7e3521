# The nominal design (the shipped poles, designed once on the shipped rig) tested on 1000
# plants whose lateral magnet stiffness, yaw inertia and mass are each within ±20 % of the
# rig file's (a Latin hypercube), 5 s of the step100 scenario each (docs/sweeps.md).
name: robust20
controller: fixed
scenario: step100
duration: 5.0
seed: 1
sampling: {method: lhs, cases: 1000}
parameters:
  permanent_magnets.K_y: {scale: [0.8, 1.2]}
  platform.J_z: {scale: [0.8, 1.2]}
  platform.mass: {scale: [0.8, 1.2]}
judge:
  require: [stable, levitated, zero_power, offset_ok]
report:
  map: [permanent_magnets.K_y, platform.J_z]
  worst: 5
