"""
The node suite's loop without ROS.

The sampled-data loop (pure Python, or compiled with numba) and the continuous-time study
that serves the tests as an independent oracle.
"""
