# A test track: both PM rails misaligned as one sine (0.1 mm, 0.3 m wavelength), the
# electromagnets' rail straight. At speed V the platform sees it at f = V / 0.3 m.
name: sine
length: 20.0              # m
max_acceleration: 1.0     # m/s^2
rails:
  pm_left:  {kind: sine, amplitude: 1.0e-4, wavelength: 0.3}
  pm_right: {kind: sine, amplitude: 1.0e-4, wavelength: 0.3}
  em:       {kind: none}
