# Load-side excitation for identification (`maglev identify`, docs/identification.md): sines
# of the lateral force and the yaw moment at multiples of 0.5 Hz from 1 s, so that with the
# controller's default probe (period 2 s from 1 s: --param controller.probe_axes=ab) every
# signal of the loop repeats every 2 s. The force fixes the mass (a probe through the coils
# alone gives only ratios to k_i), the moment the yaw inertia. 60 s: 29 periods, 27 used.
name: identify
duration: 60.0
segments:
  - {start: 1.0, force_y: 20.0, shape: sine, frequency: 1.5}
  - {start: 1.0, force_y: 20.0, shape: sine, frequency: 6.5}
  - {start: 1.0, force_y: 20.0, shape: sine, frequency: 13.5}
  - {start: 1.0, torque_z: 8.0, shape: sine, frequency: 2.5}
  - {start: 1.0, torque_z: 8.0, shape: sine, frequency: 9.5}
