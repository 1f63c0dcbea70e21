"""
Direct self-tuning regulator (direct model-reference adaptive control) as ROS 2 nodes.

The package has four layers, one subpackage each:

- :mod:`direct_str_ros.core`: the mathematics (plant, discretization, reference signal,
  reference model, adaptive law, matching equations, validation, sample period), plain typed
  Python without rclpy;
- :mod:`direct_str_ros.offline`: the node suite's sampled-data loop run without ROS (pure
  Python, or compiled with numba) and the continuous-time oracle the tests compare it with;
- :mod:`direct_str_ros.nodes`: the rclpy nodes, thin shells around the core, and the parts of
  their shared shell (tick scheduling, lockstep gate, inputs, parameters, diagnostics);
- :mod:`direct_str_ros.tools`: what users run besides the nodes (``run_scenario``, results,
  parameter files, ``benchmark``).
"""
