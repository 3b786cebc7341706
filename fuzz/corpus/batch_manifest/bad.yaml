steps: [truth, simulate, estimate, estimate]
estimate: {directions: many}
sessions:
  - {path: nowhere-*}
  - {rig: x}
scenes:
  - {scene: default, name: "a/b", grid: {seed: []}}
  - {scene: default, set: [1, 2]}
