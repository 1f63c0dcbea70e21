# One robust modification on top of ../robustness_study.yaml (see there).
controller:
  ros__parameters:
    leakage: sigma
    leakage_gain: 0.1
