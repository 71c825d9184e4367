image: map.pgm
resolution: 0.1
origin: [-16.048364, -39.645158, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
