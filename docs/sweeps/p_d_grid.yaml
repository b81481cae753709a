# A parameter grid in YAML: three donor probabilities x two c_time values on the plain
# scene, 5 seeds each (30 runs of 300 min).
name: p_d_grid
scenes: [plain]
seeds: {start: 0, count: 5}
grid:
  p_d: [0.0005, 0.001, 0.002]
  c_time: [10, 450]
