# Rohrs, Valavani, Athans & Stein (1985), "Robustness of continuous-time adaptive control
# algorithms in the presence of unmodeled dynamics", IEEE Trans. Automatic Control 30(9):
# the plant 2/(s + 1) has unmodelled actuator dynamics 229/(s^2 + 30 s + 229); the
# controller is designed for the first-order part with the model 3/(s + 3), gamma = 1 and
# gains starting near their tuned values (k_y = -0.65, k_r = 1.14). The command
# r = 0.3 + 1.85 sin(16.1 t) excites the unmodelled dynamics, and the unmodified law goes
# unstable (here at t of about 21 s). The files in robustness/ add one robust modification
# each; scripts/robustness_study.py runs them all and draws docs/robustness_study.png:
#
#   run_scenario --params-file config/robustness_study.yaml
#   run_scenario --params-file config/robustness_study.yaml \
#                --params-file config/robustness/sigma.yaml
/**:
  ros__parameters:
    rate_hz: 500.0

reference_generator:
  ros__parameters:
    waveform: sine
    offset: 0.3
    amplitude: 1.85
    angular_frequency: 16.1

reference_model:
  ros__parameters:
    a_m: -3.0
    b_m: 3.0

plant:
  ros__parameters:
    schedule_times: [0.0]
    schedule_a: [-1.0]
    schedule_b: [2.0]
    actuator_natural_frequency: 15.132745950421556  # sqrt(229) rad/s
    actuator_damping_ratio: 0.9912279006826347      # 30 / (2 sqrt(229))

controller:
  ros__parameters:
    gamma_y: 1.0
    gamma_r: 1.0
    initial_gain_y: -0.65
    initial_gain_r: 1.14

lockstep_clock:
  ros__parameters:
    duration: 120.0
