"""
The node suite's loop without ROS, and the results it writes.

The sampled-data loop (pure Python, or compiled with numba), the continuous-time study that
serves the tests as an independent oracle, and the results file (rows streamed to CSV, the
summary) that the lockstep clock and the tools write.
"""
