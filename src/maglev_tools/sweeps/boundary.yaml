# Where the nominal design stops working: the coil gap from 0.9 to 2.4 times the rig
# file's (the force per ampere falls as 1/gap^2) against the lateral magnet stiffness from
# 0.5 to 6 times, an 11 x 11 grid of 3 s step100 runs (docs/sweeps.md).
name: boundary
controller: fixed
scenario: step100
duration: 3.0
seed: 1
sampling: {method: grid, points: 11}
parameters:
  electromagnets.gap: {scale: [0.9, 2.4]}
  permanent_magnets.K_y: {scale: [0.5, 6.0]}
report:
  map: [electromagnets.gap, permanent_magnets.K_y]
