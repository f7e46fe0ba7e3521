# A 20 m lab track with rails laid to ordinary tolerances (illustrative figures, not a
# survey): each rail's lateral misalignment is seeded random irregularity, a displacement
# PSD proportional to lambda^2 between 0.2 m and 5 m wavelength, at the RMS given [m].
# Replace with a measured table (kind: table, x: [...], r: [...]) for a real track.
name: lab
length: 20.0              # m, end stops at 0 and 20 m
max_acceleration: 1.0     # m/s^2, the drive's limit
rails:
  pm_left:  {kind: random, rms: 5.0e-5, wavelengths: [0.2, 5.0], seed: 1}
  pm_right: {kind: random, rms: 5.0e-5, wavelengths: [0.2, 5.0], seed: 2}
  em:       {kind: random, rms: 3.0e-5, wavelengths: [0.2, 5.0], seed: 3}
