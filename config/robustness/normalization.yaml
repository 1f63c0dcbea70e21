# One robust modification on top of ../robustness_study.yaml (see there).
controller:
  ros__parameters:
    normalization: 1.0
