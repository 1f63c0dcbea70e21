# The reference model's own parameters (nodes/reference_model_node.py); the sampling
# parameters are in sampling.yaml. Every default is the field of ReferenceModelConfig, whose
# __post_init__ checks the rule. The format: nodes/parameter_schema.py. How to add a
# parameter: docs/architecture.md.
reference_model:
  config: direct_str_ros.core.reference_model.ReferenceModelConfig
  parameters:
    a_m:
      type: double
      description: >-
        Model pole a_m, 1/s (first-order shorthand: numerator = [b_m], denominator =
        [-a_m]).
      constraints: a_m < 0 (stable); its default when numerator or denominator is given
    b_m:
      type: double
      description: Model input gain b_m (first-order shorthand).
      constraints: finite, nonzero; its default when numerator or denominator is given
    order:
      type: integer
      description: Order n of the model. Above 1 the model is given by numerator and denominator.
      read_only: true
      constraints: 'whole number, 1 <= order <= {MAX_ORDER}'
      range: {from: 1, to: MAX_ORDER, step: 1}
    numerator:
      type: double_array
      description: >-
        Numerator [c_1, ..., c_n] of the model c_1 s^(n-1) + ... + c_n over the
        denominator, highest power of s first (leading zeros for a relative degree above
        one). Default and denominator default: a_m and b_m are in force.
      constraints: order finite coefficients, not all zero
    denominator:
      type: double_array
      description: >-
        Denominator [d_1, ..., d_n] of the model: the monic s^n + d_1 s^(n-1) + ... + d_n
        without its leading 1.
      constraints: >-
        order finite coefficients; stable: every pole in the open left half plane
    # not set by default: ROS 2 has no empty double array, and the continuous model is the
    # default
    discrete_denominator:
      type: double_array
      description: >-
        The discrete model instead of the continuous one: the direct self-tuner's desired
        response y_m = A_m(1) q^-d0 / A_m* r (static gain 1), A_m = q^n + a_m1 q^(n-1) +
        ... + a_mn given as [a_m1, ..., a_mn]: y_m(k) = A_m(1) r(k - d0) - a_m1 y_m(k-1) -
        ... - a_mn y_m(k-n), r(k) the command of tick k (the reference topic carries one
        tick of that delay). One step per tick: meant for the node's own sample period, the
        self-tuner's (model_denominator_q of the controller at its rate_hz). Not set: the
        continuous model is in force.
      constraints: >-
        1..{MAX_ORDER} finite coefficients; stable: every root strictly inside the unit
        circle (checked at start and at every change); a_m, b_m, order, numerator,
        denominator at their defaults; its length fixed at start
    discrete_delay:
      type: integer
      description: >-
        d0 of the discrete model, ticks from a command to the first response to it: the
        controller's str_delay, with either trigger.
      read_only: true
      constraints: >-
        whole number, 1 <= discrete_delay <= {MAX_DELAY}; 1 unless discrete_denominator is
        set
      range: {from: 1, to: MAX_DELAY, step: 1}
    initial_output:
      type: double
      description: Model output y_m at start.
      read_only: true
      constraints: finite
