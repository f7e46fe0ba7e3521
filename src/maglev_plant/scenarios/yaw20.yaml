# A constant 20 N*m yaw moment: the zero-power controller settles at a yaw angle.
name: yaw20
duration: 4.0          # s
segments:
  - {start: 0.5, torque_z: 20.0, shape: step}     # N*m
