"""
The mathematics of the direct self-tuning regulator, without rclpy (a test enforces it).

Each equation is one plain function over floats (``zoh_coefficients``,
``interval_coefficients``, ``reference_value``, ``control``, ``integrate_gains``): the nodes
call them through the small stateful classes beside them, and the offline loop calls the same
functions, in pure Python or compiled by numba.
"""
