steps: [estimate, truth]
composite: {object: twin, samples: 4}
simulate: {noise: on, jobs: 1}
scenes:
  - scene: tiny.yaml
    name: sweep
    set: {noise.read_noise_e: 3.0, effects.response_curve.gamma: 1.8}
    grid: {"frames[*].r_px": [0.5, 1.0, 2.0], seed: [1, 2]}
  - scene: default
    camera: cam0
    rig: sim
    grid: {"frames[1].l_px": [0.5, 3]}
