# The lesson's numerical study with the other law: the same plant, reference and reference
# model as config/lesson_study.yaml (500 Hz, r = 1 + 0.35 sin(0.6 t), a_m = -1.5, b_m = 1.5,
# (a, b) = (-0.6, 1.2) until t = 20 s, then (-1.0, 0.8), 40 s), controlled by the direct
# self-tuner (Algorithm 3.3) of first order with d0 = 1: A_m = q - exp(a_m h), the lesson's
# reference model sampled at h = 2 ms, so tracking_error means what it means for the MRAC;
# theta(0) = [1, 0], P(0) = 100 I, forgetting 0.98 (a memory of about 50 ticks, 0.1 s: the
# plant changes at t = 20 s). The control of tick k uses the plant output of tick k
# (trigger: input), as the book computes it.
#
#   run_scenario --params-file config/lesson_study_direct_str.yaml
/**:
  ros__parameters:
    rate_hz: 500.0

reference_generator:
  ros__parameters:
    waveform: sine
    offset: 1.0
    amplitude: 0.35
    angular_frequency: 0.6

reference_model:
  ros__parameters:
    a_m: -1.5
    b_m: 1.5
    initial_output: 0.0

plant:
  ros__parameters:
    initial_output: 0.0
    schedule_times: [0.0, 20.0]
    schedule_a: [-0.6, -1.0]
    schedule_b: [1.2, 0.8]

controller:
  ros__parameters:
    law: direct_str
    trigger: input
    sign_b: 1
    str_order: 1
    str_delay: 1
    model_denominator_q: [-0.997004495503373]  # -exp(a_m h) = -exp(-1.5 / 500)
    forgetting: 0.98
    covariance_initial: 100.0
    initial_parameters: [1.0, 0.0]
    input_timeout: 0.5
    safe_control: 0.0

lockstep_clock:
  ros__parameters:
    duration: 40.0
