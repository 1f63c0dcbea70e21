# The parameters every sampled-data node has (nodes/parameters.py declares them; the rules
# are checked by sampling_settings). The format: nodes/parameter_schema.py. How to add a
# parameter: docs/architecture.md.
sampling:
  parameters:
    rate_hz:
      type: double
      default: 100.0
      description: >-
        Tick rate of the node, Hz: a timer on the node clock (simulated time with
        use_sim_time; in lockstep the ticks follow the clock's advances). Can change at
        runtime only outside lockstep.
      constraints: '{MIN_RATE_HZ:g} <= rate_hz <= {MAX_RATE_HZ:g}'
      range: {from: MIN_RATE_HZ, to: MAX_RATE_HZ}
    lockstep:
      type: bool
      default: false
      description: >-
        Run in lockstep with the lockstep_clock: tick k uses exactly the inputs of tick
        k - 1 and waits for them. Requires use_sim_time:=true.
      read_only: true
    diagnostics_period:
      type: double
      default: 1.0
      description: >-
        Period of the report on /diagnostics, wall-clock seconds (so that a node whose
        simulated clock stands still still reports).
      read_only: true
      constraints: '{MIN_DIAGNOSTICS_PERIOD:g} <= it <= {MAX_TIMER_PERIOD:g}'
      range: {from: MIN_DIAGNOSTICS_PERIOD, to: MAX_TIMER_PERIOD}
    tick_offset:
      type: double
      default: 0.0
      description: >-
        Phase of the ticks in the period, s: outside lockstep the node ticks at
        k/rate_hz + tick_offset of its clock, so nodes in a chain can be phased (the
        controller just after the plant publishes) to shorten the sensor-to-actuation
        latency.
      read_only: true
      constraints: '0 <= tick_offset < 1/rate_hz; 0 in lockstep'
    start_time:
      type: double
      default: 0.0
      description: >-
        The instant the node counts its time from (schedule, reference, simulation),
        seconds of its clock (with the system clock: seconds since the epoch); the node
        does not tick before it. Give nodes started separately the same start_time and
        they count from the same instant. 0: the own start of the node.
      read_only: true
      constraints: 'finite, >= 0; 0 in lockstep'
    realtime_priority:
      type: integer
      default: 0
      description: >-
        SCHED_FIFO priority of every thread of the process (executor and DDS); 0: normal
        scheduling. The node refuses to start where it is not permitted.
      read_only: true
      constraints: '0..{MAX_PRIORITY}; needs CAP_SYS_NICE or an rtprio limit'
      range: {from: 0, to: MAX_PRIORITY, step: 1}
    cpu:
      type: integer
      default: -1
      description: 'CPU to pin every thread of the process to; -1: any.'
      read_only: true
      constraints: '-1, or one of the CPUs the process may use'
    lock_memory:
      type: bool
      default: false
      description: "Lock the process's memory into RAM (mlockall): no page faults in a tick."
      read_only: true
      constraints: 'needs CAP_IPC_LOCK or a memlock limit'
    timing_log:
      type: string
      default: ''
      description: >-
        File (.npz) the node writes its per-tick wall-clock timings to when it is
        destroyed, for the benchmark; empty: no timings are kept.
      read_only: true

# Only a node that subscribes to inputs has these.
inputs:
  parameters:
    input_timeout:
      type: double
      default: DEFAULT_INPUT_TIMEOUT
      description: >-
        Seconds of node time without a good sample before an input counts as stale
        (what the node then does depends on the node).
      constraints: '2/rate_hz < input_timeout <= {MAX_INPUT_TIMEOUT:g}'
