# Accelerate, cruise, brake on the lab track under the 100 N step (issue 21): the drive's
# acceleration pitches the platform and, through the magnets' K_yz, yaws it (docs/model.md).
name: accel_brake
duration: 9.5
track: lab
motion:
  x0: 2.0
  v0: 0.0
  phases: [[2.0, 0.0], [4.5, 1.0], [7.0, 0.0], [9.5, -1.0]]   # [until s, m/s^2]
segments:
  - {start: 0.5, force_y: 100.0, shape: step}
