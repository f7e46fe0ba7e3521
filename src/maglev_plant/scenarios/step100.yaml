# The paper's test (Fig. 4): a constant 100 N lateral load at the centre of gravity.
name: step100
duration: 6.0          # s
segments:
  - {start: 0.5, force_y: 100.0, shape: step}     # N, from 0.5 s to the end
