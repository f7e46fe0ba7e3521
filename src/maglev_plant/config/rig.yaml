# Default rig parameter set for the two active-axes maglev test rig.
#
# SI units everywhere. A plain number is read in the SI unit named in its comment; a string
# such as "5 mm" or "3.93e-4 H*m" is also accepted and converted (see docs/rig-parameters.md).
# Provenance: "assumed" = a plausible value chosen for the project (the paper gives only the
# mass and the 100 N test load); "paper" = taken from the paper; "measured" = identified on
# the real rig. Replace values with identified ones and mark them "measured".
#
# Loaded and validated in exactly one place: maglev_plant.rig.load_rig().

name: default-200kg          # free text, copied into every bag and gains file

platform:
  mass: 200.0                # kg, paper ("about 200 kg")
  J_x: 8.0                   # kg*m^2, roll inertia about the centre of gravity, assumed
  J_y: 20.0                  # kg*m^2, pitch inertia about the centre of gravity, assumed
  J_z: 25.0                  # kg*m^2, yaw inertia, assumed
  J_xz: 0.0                  # kg*m^2, product of inertia, assumed (xz symmetry)
  h: 0.08                    # m, centre of gravity above the magnet plane, assumed
  a1: 0.10                   # m, magnet lines run from x = a1 ..., assumed
  a2: 0.45                   # m, ... to x = a2; active axes at x = +a2 (a) and -a2 (b), assumed
  b: 0.20                    # m, lateral offset of the magnet lines (+-b), assumed

permanent_magnets:           # per magnet line (K = k * l), four lines M1..M4
  K_z: 5.0e4                 # N/m, vertical stiffness, assumed
  K_y: -3.0e4                # N/m, lateral stiffness (negative: unstable), assumed
  C_z: 50.0                  # N*s/m, vertical damping (eddy currents), assumed
  C_y: 50.0                  # N*s/m, lateral damping, assumed
  K_yz: 6.0e6                # N/m^2, dK_y/dz: lateral/vertical coupling (zero at y = 0), assumed
  linear_range: 0.010        # m, lateral range of the linear law (paper, Fig. 1: +-10 mm)
  # map_file: pm_map.yaml    # optional: measured force map per unit length (see
  #                          # docs/rig-parameters.md); the simulator then uses it instead of
  #                          # the law above, the design still uses K_y and K_z

electromagnets:              # each of the four coils (two opposing pairs)
  turns: 500                 # 1, assumed
  area: 2.5e-3               # m^2, pole flux section, assumed
  gap: 0.005                 # m, nominal air gap d, assumed
  bias_current: 3.0          # A, i0 held by the amplifier's common-mode loop, assumed
  resistance: 3.0            # ohm, coil resistance R, assumed
  height: 0.0                # m, line of action above the magnet plane (h'), assumed

amplifier:
  supply_voltage: 60.0       # V, each coil voltage is limited to +-supply, assumed
  common_mode_gain: 60.0     # V/A, analog common-mode current loop gain, assumed

stops:
  lateral: 0.004             # m, touchdown stops at +-4 mm at the sensor points, assumed
  stiffness: 5.0e7            # N/m, contact stiffness of a stop (beats the coil pull at 1 mm), assumed
  damping: 2.0e4              # N*s/m, contact damping of a stop, assumed

sensors:
  position_gain: 1000.0      # V/m, K_s (+-10 V = +-10 mm), assumed
  position_noise: 2.0e-6     # m rms, assumed
  shunt: 0.1                 # ohm, R_s, assumed
  current_noise: 5.0e-3      # A rms, assumed
  adc_bits: 16               # 1, converter resolution, assumed
  adc_range: 10.0            # V, converters read +-adc_range, assumed
  current_gain: 1.0          # V/A, shunt amplifier output per ampere (R_s * amplifier gain 10), assumed

io:                          # I/O board wiring and calibration (hardware driver, board emulator)
  channels: [y_a, y_b, i_1, i_2, i_3, i_4]   # signal on converter channel 0..5
  offsets: [0, 0, 0, 0, 0, 0]                # counts each channel reads at zero signal
  # the gains K_s (position_gain) and R_s (shunt, via current_gain) are in sensors above

loop:
  rate: 1000.0               # Hz, control loop rate (period 1 ms), assumed

limits:
  max_force: 200.0           # N, largest lateral load the injector may apply, assumed
  max_torque: 60.0           # N*m, largest yaw moment the injector may apply, assumed
  max_force_rate: 1.0e5      # N/s, fastest change of the lateral load, assumed
  max_torque_rate: 3.0e4     # N*m/s, fastest change of the yaw moment, assumed

simulation:
  substeps: 2                # 1, RK4 substeps per loop period in the plant simulator
