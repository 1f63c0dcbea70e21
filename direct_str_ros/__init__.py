"""
Direct self-tuning regulator (direct model-reference adaptive control) as ROS 2 nodes.

The mathematics lives in modules without any rclpy import (:mod:`.plant`,
:mod:`.reference_signal`, :mod:`.reference_model`, :mod:`.adaptive_law`, :mod:`.matching`,
:mod:`.discretization`, :mod:`.sampled_input`, :mod:`.sampled_loop`); the ``*_node`` modules
are thin rclpy shells around them.
"""
