# Issue 14's stall target offline: the controller's answers (and horizons) lost for 150 ms,
# 165 ms or 300 ms at 3.0 s of step100 (settled at zero power under 100 N), as in a SIGSTOP
# of the observer or the controller, ridden through on the command horizon (150 samples,
# the default, or 300), by itself or with the plant side's feedback on the deviation from
# the prediction (horizon_feedback; the graph's default). 20 plants within ±5 % of the rig
# file's lateral stiffness and mass, each with its own sensor noise (docs/design.md,
# "Command horizon").
name: stall150
controller: fixed
scenario: step100
duration: 5.0
seed: 1
sampling: {method: lhs, cases: 20}
parameters:
  permanent_magnets.K_y: {scale: [0.95, 1.05]}
  platform.mass: {scale: [0.95, 1.05]}
choices:
  command_drops: [[[3.0, 0.15]], [[3.0, 0.165]], [[3.0, 0.3]]]
  horizon: [150, 300]
  horizon_feedback: [false, true]
judge:
  require: [stable, levitated]
report:
  map: [permanent_magnets.K_y, platform.mass]
  worst: 3
