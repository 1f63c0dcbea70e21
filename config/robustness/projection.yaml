# One robust modification on top of ../robustness_study.yaml (see there).
controller:
  ros__parameters:
    gain_y_min: -3.0
    gain_y_max: 0.0
    gain_r_min: 0.0
    gain_r_max: 3.0
