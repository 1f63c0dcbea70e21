# One robust modification on top of ../robustness_study.yaml (see there).
controller:
  ros__parameters:
    leakage: e_modification
    leakage_gain: 0.5
