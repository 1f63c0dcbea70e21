"""
The four nodes in separate processes on wall-clock time, as ``ros2 run`` starts them.

Nothing here is timed: the test waits (bounded) for the controller to report that it is
adapting with every input fresh, then checks what the loop published.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.tools.processes import start_node, stop
from direct_str_ros.tools.scenario import NODES
from helpers import Driver, spin_until


def test_separate_processes_on_wall_clock_close_the_loop(ros, processes):
    processes += [start_node(name, '-r', '__ns:=/wall') for name in NODES]
    reports: dict[str, list[DiagnosticStatus]] = {'adaptive control': [], 'tick rate': []}

    def keep(message: DiagnosticArray) -> None:
        for status in message.status:
            node, _, task = status.name.partition(': ')
            if node == 'wall/controller':
                assert status.hardware_id == '/wall/controller'
                reports[task].append(status)

    driver = ros.node(Driver(ros.context,
                             listen_to=('/wall/control', '/wall/controller/gain_r')))
    driver.create_subscription(DiagnosticArray, '/diagnostics', keep, 10)
    executor = ros.executor(driver)
    spin_until(executor, lambda: any(r.level == DiagnosticStatus.OK and r.message == 'adapting'
                                     for r in reports['adaptive control'][1:]),
               timeout=60.0, what='the controller to report OK while adapting')
    count = len(driver.received['/wall/control'])
    spin_until(executor, lambda: len(driver.received['/wall/control']) >= count + 50,
               timeout=60.0, what='50 more control samples')
    assert stop(processes) == [0, 0, 0, 0], [process.stdout.read() for process in processes]
    assert all(math.isfinite(u) for u in driver.received['/wall/control'])
    gains = driver.received['/wall/controller/gain_r']
    assert gains[-1] > 0.0  # adaptation moved k_r towards b_m/b > 0 from its initial 0
    status = {pair.key: pair.value for pair in reports['adaptive control'][-1].values}
    assert int(status['ticks']) > 0
    rate = {pair.key: pair.value for pair in reports['tick rate'][-1].values}
    assert float(rate['rate_hz']) == 100.0
    assert float(rate['achieved_rate_hz']) > 0.0
