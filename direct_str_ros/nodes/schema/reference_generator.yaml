# The reference generator's own parameters (nodes/reference_generator_node.py); the sampling
# parameters are in sampling.yaml. Every default is the field of ReferenceSignalConfig,
# whose __post_init__ checks the rule. The format: nodes/parameter_schema.py. How to add a
# parameter: docs/architecture.md.
reference_generator:
  config: direct_str_ros.core.reference_signal.ReferenceSignalConfig
  parameters:
    waveform:
      type: string
      description: >-
        Command waveform: sine = offset + amplitude*sin(w*t); square = offset +
        amplitude*sgn(sin(w*t)); step = offset, then offset + amplitude from step_time;
        constant = offset.
      constraints: 'one of {WAVEFORMS}'
    offset:
      type: double
      description: Offset of the command.
      constraints: finite
    amplitude:
      type: double
      description: Amplitude of the command (height of the step).
      constraints: 'finite; |offset| + |amplitude| finite'
    angular_frequency:
      type: double
      description: Angular frequency w of sine and square, rad/s.
      constraints: '0 <= it <= {MAX_ANGULAR_FREQUENCY:g}; > 0 for square'
      range: {from: 0.0, to: MAX_ANGULAR_FREQUENCY}
    step_time:
      type: double
      description: Time of the step, s since start.
      constraints: finite
