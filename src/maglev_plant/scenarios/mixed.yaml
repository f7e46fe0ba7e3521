# Exercise every shape: an off-centre step, a ramp, a sine, a chirp and band-limited noise.
name: mixed
duration: 8.0
segments:
  - {start: 0.5, end: 3.0, force_y: 60.0, x: 0.2, shape: step}
  - {start: 3.0, end: 5.0, force_y: -50.0, shape: ramp, rise: 0.5}
  - {start: 5.0, end: 6.0, force_y: 20.0, shape: sine, frequency: 2.0}
  - {start: 6.0, end: 7.0, torque_z: 5.0, shape: chirp, f0: 0.5, f1: 5.0}
  - {start: 7.0, end: 8.0, force_y: 5.0, shape: noise, bandwidth: 20.0, seed: 3}
