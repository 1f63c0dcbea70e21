"""
The four nodes in separate processes on wall-clock time, as ``ros2 run`` starts them.

Nothing here is timed: the test waits (bounded) for the controller to report that it is
adapting with every input fresh, then checks what the loop published.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from helpers import Driver, make_executor, ros_context, spin_until, start_node, stop_processes

MODULES = ('plant_node', 'reference_generator_node', 'reference_model_node', 'controller_node')


def test_separate_processes_on_wall_clock_close_the_loop():
    processes = [start_node(module, '-r', '__ns:=/wall') for module in MODULES]
    reports: list[DiagnosticStatus] = []
    try:
        with ros_context() as context:
            driver = Driver(context, listen_to=('/wall/control', '/wall/controller/gain_r'))
            driver.create_subscription(
                DiagnosticArray, '/diagnostics',
                lambda msg: reports.extend(
                    s for s in msg.status if s.name.endswith('/wall/controller')), 10)
            executor = make_executor(context, driver)
            spin_until(executor, lambda: any(
                r.level == DiagnosticStatus.OK and r.message == 'adapting' for r in reports[1:]),
                timeout=60.0, what='the controller to report OK while adapting')
            count = len(driver.received['/wall/control'])
            spin_until(executor, lambda: len(driver.received['/wall/control']) >= count + 50,
                       timeout=60.0, what='50 more control samples')
            executor.shutdown()
            driver.destroy_node()
    finally:
        codes = stop_processes(processes)
    assert codes == [0, 0, 0, 0], [process.stdout.read() for process in processes]
    assert all(math.isfinite(u) for u in driver.received['/wall/control'])
    gains = driver.received['/wall/controller/gain_r']
    assert gains[-1] > 0.0  # adaptation moved k_r towards b_m/b > 0 from its initial 0
    status = {pair.key: pair.value for pair in reports[-1].values}
    assert int(status['ticks']) > 0
    assert float(status['achieved_rate_hz']) > 0.0
