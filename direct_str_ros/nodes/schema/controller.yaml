# The controller's own parameters (nodes/controller_node.py); the sampling parameters are in
# sampling.yaml. A section naming a config takes its defaults from that core dataclass,
# whose __post_init__ checks the rules; sign_b is a field of both laws' configurations (one
# parameter, in adaptive_law). Every parameter is declared whatever the law. The format:
# nodes/parameter_schema.py. How to add a parameter: docs/architecture.md.
lifecycle:
  parameters:
    autostart:
      type: bool
      default: true
      description: >-
        Configure and activate at start (the lifecycle services change the state then on);
        false: stay unconfigured until told.
      read_only: true

control_law:
  config: direct_str_ros.core.control_law.ControlLawConfig
  parameters:
    law:
      type: string
      description: >-
        The control law: mrac (the lesson's direct adaptive law, u = k_y*y + k_r*r) or
        direct_str (the direct self-tuning regulator of Astrom and Wittenmark, Alg. 3.3).
      read_only: true
      constraints: 'one of {LAWS}'
    trigger:
      type: string
      description: >-
        What runs a tick: timer (tick k uses the samples of tick k - 1) or input (each new
        plant_output sample, at once: the control of tick k from the plant output of tick k,
        as the self-tuner of the book; in lockstep the tick waits for the samples of its own
        tick; on wall-clock time the timer then acts only when the sample is overdue, so
        stale inputs still reach safe_control on time).
      read_only: true
      constraints: 'one of {TRIGGERS}'

# The lesson's law (law: mrac).
adaptive_law:
  config: direct_str_ros.core.adaptive_law.AdaptiveLawConfig
  parameters:
    gamma_y:
      type: double
      description: Adaptation gain of the feedback gain k_y.
      constraints: gamma_y > 0
    gamma_r:
      type: double
      description: Adaptation gain of the feedforward gain k_r.
      constraints: gamma_r > 0
    sign_b:
      type: integer
      description: >-
        Known sign of the plant input gain b (the control direction); fixed at start:
        reversing the direction of a running adaptive loop is never safe.
      read_only: true
      constraints: +1 or -1
      range: {from: -1, to: 1, step: 2}
    initial_gain_y:
      type: double
      description: k_y at start and after ~/reset.
      constraints: finite, within the gain box
    initial_gain_r:
      type: double
      description: k_r at start and after ~/reset.
      constraints: finite, within the gain box
    leakage:
      type: string
      description: >-
        Leakage of the gains: none; sigma (dk/dt = ... - leakage_gain*k); e_modification
        (dk/dt = ... - leakage_gain*|e|*k).
      constraints: 'one of {LEAKAGES}'
    leakage_gain:
      type: double
      description: >-
        sigma or mu of the leakage (e_modification WARNs while leakage_gain*|e|/rate_hz > 2:
        its explicit Euler step is then unstable).
      constraints: 'finite, >= 0; < 2*rate_hz with sigma'
    dead_zone:
      type: double
      description: >-
        No adaptation while |e| <= dead_zone; outside, adaptation on the excess
        |e| - dead_zone (continuous dead zone).
      constraints: 'finite, >= 0'
    normalization:
      type: double
      description: The gradient term is divided by 1 + normalization*(y^2 + r^2).
      constraints: 'finite, >= 0'
    gain_y_min:
      type: double
      description: Lower bound of gain_y (projection); -inf for none.
      constraints: not NaN, < gain_y_max
    gain_y_max:
      type: double
      description: Upper bound of gain_y (projection); inf for none.
      constraints: not NaN, > gain_y_min
    gain_r_min:
      type: double
      description: Lower bound of gain_r (projection); -inf for none.
      constraints: not NaN, < gain_r_max
    gain_r_max:
      type: double
      description: Upper bound of gain_r (projection); inf for none.
      constraints: not NaN, > gain_r_min
    anti_windup:
      type: string
      description: >-
        While the control is limited: conditional (do not adapt in the direction that
        deepens the saturation) or none.
      constraints: 'one of {ANTI_WINDUPS}'
    adapt:
      type: bool
      description: >-
        Adapt the gains; false: run with the gains fixed (from the start: the initial or
        resumed gains, for commissioning and for comparing fixed and adaptive control; at
        runtime: the held gains). ~/set_adaptation sets it.

# What both laws share: the safe control (the law's, limits' and excitation's
# configurations are the node's own parts of ControllerConfig), the limits, the divergence.
controller:
  config: direct_str_ros.core.controller.ControllerConfig
  given: [law, limits, excitation]
  parameters:
    safe_control:
      type: double
      description: Control published while inputs are missing or stale (adaptation frozen).
      constraints: 'finite, within [control_min, control_max]'

control_limits:
  config: direct_str_ros.core.control_limits.ControlLimitsConfig
  parameters:
    control_min:
      type: double
      description: Lower limit of the published control; -inf for none.
      constraints: not NaN, < control_max
    control_max:
      type: double
      description: Upper limit of the published control; inf for none.
      constraints: not NaN, > control_min
    control_rate_limit:
      type: double
      description: Largest change of the control per second; inf for none.
      constraints: '> 0'

excitation:
  config: direct_str_ros.core.controller.ExcitationConfig
  parameters:
    excitation_window:
      type: double
      description: Seconds over which ~/excitation averages phi*phi^T.
      constraints: '> 0, at most {MAX_EXCITATION_WINDOW_TICKS} ticks (/ rate_hz s)'
    excitation_threshold:
      type: double
      description: >-
        Excitation below this WARNs (and freezes adaptation with
        freeze_on_low_excitation).
      constraints: 'finite, >= 0'
    freeze_on_low_excitation:
      type: bool
      description: Freeze adaptation while ~/excitation is below excitation_threshold.

# Checked by the node (build_config); the default is the core's divergence limit.
divergence:
  parameters:
    magnitude_limit:
      type: double
      default: DIVERGENCE_LIMIT
      description: >-
        A gain or control beyond this magnitude (or not finite) reports ERROR: the loop is
        diverging.
      constraints: '0 < magnitude_limit <= {MAX_MAGNITUDE_LIMIT:g}'

# The direct self-tuner (law: direct_str); its sign_b is the parameter of adaptive_law.
direct_str:
  config: direct_str_ros.core.direct_str.DirectStrConfig
  parameters:
    str_order:
      type: integer
      description: 'direct_str: the order n of the plant (R and S of degree n - 1).'
      read_only: true
      constraints: 'whole number, 1..{MAX_STR_ORDER}'
      range: {from: 1, to: MAX_STR_ORDER, step: 1}
    str_delay:
      type: integer
      description: >-
        direct_str: the pole excess d0 of the sampled plant (1 with trigger input for a
        plant of relative degree 1 or 2 sampled with a zero-order hold).
      read_only: true
      constraints: 'whole number, 1..{MAX_STR_DELAY}'
      range: {from: 1, to: MAX_STR_DELAY, step: 1}
    model_denominator_q:
      type: double_array
      description: >-
        direct_str: the desired closed loop A_m = q^n + a_m1 q^(n-1) + ... + a_mn as
        [a_m1, ..., a_mn]; fixed at start (the estimate belongs to one A_m). The default is
        Example 3.7's for rate_hz 2 (omega_n 1 rad/s, zeta 0.7); at another rate the
        configure warns what it asks for there.
      read_only: true
      constraints: >-
        str_order finite coefficients; every root inside the unit circle; A_m(1) != 0
    observer_q:
      # not set by default: ROS 2 has no empty double array, and d0 = 1 needs no observer
      type: double_array
      description: >-
        direct_str: the observer A_o as [a_o1, ...], degree d0 - 1; not set for d0 = 1.
      read_only: true
      constraints: 'str_delay - 1 coefficients; roots inside the unit circle'
    forgetting:
      type: double
      description: >-
        direct_str: the forgetting factor lambda of the recursive least squares.
      constraints: '0 < forgetting <= 1'
      range: {from: 0.0, to: 1.0}
    covariance_initial:
      type: double
      description: 'direct_str: P(0) = covariance_initial * I, at start and after ~/reset.'
      constraints: '> 0, <= covariance_max'
    covariance_max:
      type: double
      description: >-
        direct_str: the covariance is scaled down whenever its trace exceeds
        covariance_max * 2*str_order (no blow-up under forgetting without excitation).
      constraints: '>= covariance_initial'
    initial_parameters:
      type: double_array
      description: >-
        direct_str: the estimate [r0, ..., r(n-1), s0, ..., s(n-1)] at start and after
        ~/reset.
      constraints: '2*str_order finite entries; sign_b*r0 >= leading_coefficient_min'
    leading_coefficient_min:
      type: double
      description: >-
        direct_str: |r0| is kept at least this far from zero on the side of sign_b (an
        estimate r0 = 0 makes the law non-causal).
      constraints: '> 0'

# Checked by the node (nodes/controller_store.py).
gain_store:
  parameters:
    gain_store:
      type: string
      default: ''
      description: >-
        File the gains (with law direct_str: the estimate and its covariance) are saved to
        and resumed from at the first activation after a configure; empty: none. A store
        this controller did not write is not overwritten except by ~/save_gains.
      read_only: true
      constraints: >-
        its directory must exist and be writable; a regular file of at most
        {MAX_STORE_BYTES} bytes, or none yet
    gain_store_period:
      type: double
      default: 1.0
      description: Wall-clock seconds between saves of the gain store.
      read_only: true
      constraints: '{MIN_STORE_PERIOD:g} <= it <= {MAX_TIMER_PERIOD:g}'
      range: {from: MIN_STORE_PERIOD, to: MAX_TIMER_PERIOD}
    gain_store_key:
      type: string
      default: ''
      description: >-
        Stored with the gains; stored gains are resumed only with the same key, law and
        sign_b, and the same gammas (mrac) or str_order, str_delay, model_denominator_q and
        observer_q (direct_str). Name what the controller cannot know (e.g. the reference
        model: "a_m=-1.5 b_m=1.5").
      read_only: true
