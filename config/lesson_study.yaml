# The lesson's numerical study at 500 Hz: r = 1 + 0.35 sin(0.6 t), reference model
# a_m = -1.5, b_m = 1.5, plant (a, b) = (-0.6, 1.2) until t = 20 s, then (-1.0, 0.8),
# gamma_y = gamma_r = 1.5, gains starting at 0, 40 s.
#
#   run_scenario --params-file config/lesson_study.yaml
#   ros2 run direct_str_ros controller --ros-args --params-file config/lesson_study.yaml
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
    gamma_y: 1.5
    gamma_r: 1.5
    sign_b: 1
    initial_gain_y: 0.0
    initial_gain_r: 0.0
    input_timeout: 0.5
    safe_control: 0.0

lockstep_clock:
  ros__parameters:
    duration: 40.0
