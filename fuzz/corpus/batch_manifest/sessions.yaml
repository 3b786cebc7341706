steps: [estimate, diagnose]
estimate: {psf: exact, directions: 64, jobs: 1}
diagnose: {effects: "+response_curve", motion: frame, candidates: on, candidate_frames: 12, report: off}
models: {rig: model.yaml}
sessions:
  - path: s1
    rig: lab
  - path: "{s1,day-*}"
    model: model.yaml
    steps: [estimate]
  - path: rig
