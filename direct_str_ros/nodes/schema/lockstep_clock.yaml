# The lockstep clock's parameters (nodes/lockstep_clock_node.py checks them at start; all
# read-only). The format: nodes/parameter_schema.py. How to add a parameter:
# docs/architecture.md.
lockstep_clock:
  parameters:
    rate_hz:
      type: double
      default: 100.0
      description: "Tick rate, Hz of simulated time; must equal the nodes' rate_hz."
      read_only: true
      constraints: '{MIN_RATE_HZ:g} <= rate_hz <= {MAX_RATE_HZ:g}'
      range: {from: MIN_RATE_HZ, to: MAX_RATE_HZ}
    sync_topics:
      type: string_array
      default: [reference, model_output, plant_output, control]
      description: Topics that must each deliver one sample per tick before time advances.
      read_only: true
      constraints: 'at least one topic, no duplicates'
    duration:
      type: double
      default: 0.0
      description: Simulated seconds to run, then stop; 0 runs until shut down.
      read_only: true
      constraints: '0 <= duration <= {MAX_DURATION:g}'
    retry_period:
      type: double
      default: 0.1
      description: Wall seconds without progress before the current time is re-published.
      read_only: true
      constraints: '{MIN_RETRY_PERIOD:g} <= it <= stall_timeout'
    stall_timeout:
      type: double
      default: 30.0
      description: >-
        Wall seconds without a completed tick before the run is given up (the executable
        then exits with 1).
      read_only: true
      constraints: '0 < it <= {MAX_STALL_TIMEOUT:g}'
    report_period:
      type: double
      default: 5.0
      description: Wall seconds between the log lines that say what a waiting run waits for.
      read_only: true
      constraints: '> 0'
    results_file:
      type: string
      default: ''
      description: >-
        Write the run to this CSV, as run_scenario's results.csv (the rows' topics are then
        sync topics too: the controller's gains, or its parameters with results_law
        direct_str); a run that fails keeps its rows as FILE.partial; empty: none.
      read_only: true
      constraints: its directory must exist
    timing_log:
      type: string
      default: ''
      description: >-
        File (.npz) the clock writes its per-tick wall-clock timings and budget to when it is
        destroyed, for the benchmark; empty: none kept.
      read_only: true
      constraints: its directory must exist
    results_law:
      type: string
      default: mrac
      description: >-
        The controller's law, for results_file's columns: mrac (the gains, from
        controller/gain_y and gain_r) or direct_str (the estimate and t0 from the array on
        controller/parameters, named as its layout names them).
      read_only: true
      constraints: one of {LAWS}
