steps: [estimate]
sessions:
  - path: s1
scenes: [{scene: default, name: d}]
