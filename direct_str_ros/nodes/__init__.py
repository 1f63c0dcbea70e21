"""
The rclpy nodes: thin shells that declare parameters, wire topics and call the core.

``plant_node``, ``reference_generator_node``, ``reference_model_node`` and
``controller_node`` build on :mod:`.sampled_node`, whose parts each do one job
(:mod:`.parameters`, :mod:`.tick_scheduler`, :mod:`.sampled_input`, :mod:`.lockstep_gate`,
:mod:`.diagnostics`, :mod:`.tick_log`); ``lockstep_clock_node`` drives simulated time for
lockstep runs; :mod:`.executors` spins them and holds the ``main()`` they share.
"""
