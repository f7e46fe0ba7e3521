# Constant speed along the lab track (issue 21), with the paper's 100 N step: 1 m/s from
# x = 2 m for 10 s (`maglev sim --scenario cruise`, or `maglev run`: the simulator).
name: cruise
duration: 10.0
track: lab
motion: {x0: 2.0, speed: 1.0}
segments:
  - {start: 0.5, force_y: 100.0, shape: step}
