# The plant node's own parameters (nodes/plant_node.py); the sampling parameters are in
# sampling.yaml. Every default is the field of PlantConfig, whose __post_init__ checks the
# rule. The format: nodes/parameter_schema.py. How to add a parameter: docs/architecture.md.
plant:
  config: direct_str_ros.core.plant.PlantConfig
  parameters:
    initial_output:
      type: double
      description: Plant output y at start.
      read_only: true
      constraints: finite
    schedule_times:
      type: double_array
      description: "Times (s since start) from which each interval's plant holds."
      constraints: >-
        first entry 0.0, strictly increasing; one entry per interval of schedule_a/b or of
        the numerators and denominators
    order:
      type: integer
      description: >-
        Plant order n; above 1 the plant is given by schedule_numerators and
        schedule_denominators.
      read_only: true
      constraints: 'whole number, 1 <= it <= {MAX_ORDER}'
      range: {from: 1, to: MAX_ORDER, step: 1}
    schedule_a:
      type: double_array
      description: >-
        First-order shorthand b/(s - a): the coefficient a in each interval, 1/s (hidden
        from the controller).
      constraints: >-
        finite, same length as schedule_times; keep the default when the
        numerators/denominators are given
    schedule_b:
      type: double_array
      description: >-
        First-order shorthand: the input gain b in each interval (hidden from the
        controller).
      constraints: >-
        finite and nonzero, same length as schedule_times; keep the default when the
        numerators/denominators are given
    schedule_numerators:
      type: double_array
      description: >-
        Numerator coefficients c_1..c_n of each interval (highest power of s first), one
        interval after the other; in force when they or the denominators differ from the
        default (the lesson's plant as transfer functions).
      constraints: 'finite, order x len(schedule_times) entries, not all zero in an interval'
    schedule_denominators:
      type: double_array
      description: >-
        Denominator coefficients d_1..d_n of s^n + d_1 s^(n-1) + ... + d_n in each
        interval, one interval after the other.
      constraints: 'finite, order x len(schedule_times) entries'
    actuator_natural_frequency:
      type: double
      description: >-
        Unmodelled second-order actuator between u and the plant (unit DC gain), natural
        frequency in rad/s; 0: none.
      constraints: 'finite, 0 <= it <= {MAX_ACTUATOR_FREQUENCY:g}'
    actuator_damping_ratio:
      type: double
      description: "The actuator's damping ratio."
      constraints: 'finite, 0 < it <= {MAX_ACTUATOR_DAMPING:g}'
    output_disturbance_amplitude:
      type: double
      description: Amplitude of a sinusoidal disturbance added to the published output.
      constraints: finite
    output_disturbance_frequency:
      type: double
      description: Its angular frequency, rad/s.
      constraints: '0 <= it <= {MAX_ANGULAR_FREQUENCY:g}'
      range: {from: 0.0, to: MAX_ANGULAR_FREQUENCY}
    output_noise_stddev:
      type: double
      description: >-
        Standard deviation of Gaussian noise added to the published output (a function of
        noise_seed and the tick: reproducible).
      constraints: 'finite, >= 0'
    noise_seed:
      type: integer
      description: Seed of the output noise and of the channel's losses.
      constraints: '0 <= it <= {MAX_NOISE_SEED}'
      range: {from: 0, to: MAX_NOISE_SEED, step: 1}
    input_disturbance:
      type: double
      description: A constant added to the control u before the plant.
      constraints: finite
    measurement_delay:
      type: integer
      description: >-
        Simulated channel: the output published at tick k is the measurement of tick
        k - measurement_delay (the initial output before that); a change at runtime keeps
        the history (a longer delay repeats past measurements, a shorter one skips some).
      constraints: 'whole number, 0 <= it <= {MAX_MEASUREMENT_DELAY}'
    measurement_dropout:
      type: double
      description: >-
        Simulated channel: the probability that a tick's measurement is lost, published as
        NaN (seeded by noise_seed, reproducible).
      constraints: '0 <= it < 1'
