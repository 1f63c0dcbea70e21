"""
The mathematics of the direct self-tuning regulators, without rclpy (a test enforces it).

Each equation is one plain function over numbers and arrays (``zoh_coefficients``,
``advance_state``, ``reference_value``, ``control``, ``integrate_gains``, ``str_step``): the
nodes call them through the small stateful classes beside them, and the offline loop calls
the same functions, in pure Python or compiled by numba.
"""
