# A slow speed sweep along the lab track (issue 21): from rest at x = 1 m, 0.2 m/s^2 for
# 12 s (0 to 2.4 m/s over 14.4 m), unloaded.
name: speed_sweep
duration: 12.0
track: lab
motion: {x0: 1.0, v0: 0.0, phases: [[12.0, 0.2]]}
segments: []
