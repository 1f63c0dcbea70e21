# Example 3.7 of Astrom and Wittenmark, Adaptive Control (2nd ed.): the direct self-tuner
# (Algorithm 3.3) on the DC motor G(s) = 1/(s(s + 1)) from voltage to angle, sampled at
# h = 0.5 s; A_m from the continuous poles with zeta = 0.7, omega = 1 (a_m1 = -1.3205,
# a_m2 = 0.4966), d0 = 1, no observer; the command a square wave of amplitude 1 and period
# 50 s; theta(0) = [1, 0, 0, 0], P(0) = 100 I. The control of tick k uses the plant output of
# tick k (trigger: input), as the book computes it. The reference model is the discrete
# desired response q^-d0 A_m(1)/A_m*, the one the self-tuner aims at.
#
#   run_scenario --params-file config/astrom_wittenmark_3_7.yaml
/**:
  ros__parameters:
    rate_hz: 2.0
    input_timeout: 2.0

reference_generator:
  ros__parameters:
    waveform: square
    offset: 0.0
    amplitude: 1.0
    angular_frequency: 0.12566370614359174  # 2 pi / 50 s

reference_model:
  ros__parameters:
    # the self-tuner's desired response y_m = q^-d0 A_m(1)/A_m* u_c: the controller's A_m
    # and d0, so tracking_error is the distance from the response the self-tuner aims at
    discrete_denominator: [-1.3205, 0.4966]
    discrete_delay: 1

plant:
  ros__parameters:
    order: 2
    schedule_times: [0.0]
    schedule_numerators: [0.0, 1.0]
    schedule_denominators: [1.0, 0.0]

controller:
  ros__parameters:
    law: direct_str
    trigger: input
    str_order: 2
    str_delay: 1
    model_denominator_q: [-1.3205, 0.4966]
    forgetting: 1.0
    covariance_initial: 100.0
    initial_parameters: [1.0, 0.0, 0.0, 0.0]

lockstep_clock:
  ros__parameters:
    duration: 500.0
