# One robust modification on top of ../robustness_study.yaml (see there).
controller:
  ros__parameters:
    dead_zone: 0.3
