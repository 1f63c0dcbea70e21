"""
The controller node on manually stepped simulated time: bad samples, stale inputs, reset.

The test plays the other three nodes: it publishes r, y and y_m, steps /clock one period at a
time, and checks what the controller publishes on its topics and on /diagnostics.
"""

import math
import time
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.core.adaptive_law import AdaptiveLawConfig, control, integrate_gains
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.offline.sampled_loop import scenario_from_parameters, simulate
from direct_str_ros.tools.scenario import run_nodes
from helpers import advance_clock, Driver, sim_params, spin_until, WAIT
import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import SetBool, Trigger

PERIOD_NS = 10_000_000  # 100 Hz
OUTPUTS = ('control', 'controller/tracking_error', 'controller/gain_y', 'controller/gain_r')


class Law:
    """The adaptive law alone (``u = theta^T phi``, ``phi = [y, r]``): the ticks' oracle."""

    def __init__(self, config: AdaptiveLawConfig = AdaptiveLawConfig()) -> None:
        self.settings, self.theta = config.settings(), config.initial_theta()

    def step(self, y: float, r: float, y_m: float, dt: float) -> SimpleNamespace:
        """Compute the control from the current gains, then integrate them over ``dt``."""
        phi, e = np.array([y, r]), y - y_m
        u = control(self.theta, phi)
        integrate_gains(self.settings, self.theta, phi, e, dt, 0)
        return SimpleNamespace(control=u, tracking_error=e, gain_y=float(self.theta[0]),
                               gain_r=float(self.theta[1]))


class Loop:
    """A controller, a driver that feeds it, and the controller's reports."""

    def __init__(self, ros, **parameters):
        # Constant test inputs do not excite the loop: no excitation WARN in these tests.
        values = {'rate_hz': 100.0, 'input_timeout': 0.05, 'safe_control': 0.25,
                  'diagnostics_period': 0.1, 'excitation_threshold': 0.0}
        values.update(parameters)
        self.controller = ros.node(ControllerNode(
            context=ros.context, parameter_overrides=sim_params(**values)))
        self.driver = ros.node(Driver(
            ros.context, publish_to=('reference', 'plant_output', 'model_output'),
            listen_to=OUTPUTS))
        self.diagnostics: list[DiagnosticStatus] = []
        self.driver.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda msg: self.diagnostics.extend(
                s for s in msg.status if s.name == 'controller: adaptive control'), 10)
        self.executor = ros.executor(self.controller, self.driver)
        self.tick = 0
        spin_until(self.executor, lambda: all(
            self.driver.pubs[t].get_subscription_count() > 0 for t in self.driver.pubs) and all(
            self.driver.count_publishers(t) > 0 for t in OUTPUTS), what='topics to match')

    def feed(self, **samples: float) -> None:
        """Publish samples (r, y, y_m by topic name) and wait until the controller has them."""
        inputs = {i.name: i for i in self.controller.inputs}
        before = {topic: inputs[topic].received for topic in samples}
        for topic, value in samples.items():
            self.driver.publish(topic, value)
        spin_until(self.executor, lambda: all(
            inputs[t].received > before[t] for t in samples), what=f'samples {samples}')

    def step(self) -> dict[str, float]:
        """Advance one period; return what the controller published at that tick."""
        counts = {topic: len(self.driver.received[topic]) for topic in OUTPUTS}
        self.tick += 1
        advance_clock(self.executor, self.driver, self.controller, self.tick * PERIOD_NS)
        spin_until(self.executor, lambda: all(
            len(self.driver.received[t]) > counts[t] for t in OUTPUTS), what='outputs')
        return {topic.split('/')[-1]: self.driver.received[topic][-1] for topic in OUTPUTS}

    def fresh_step(self, r=1.0, y=0.5, y_m=0.4) -> dict[str, float]:
        self.feed(reference=r, plant_output=y, model_output=y_m)
        return self.step()

    def wait_status(self, predicate, what, since=None, feed=None) -> DiagnosticStatus:
        """
        Return the first report (after report number ``since``) that satisfies ``predicate``.

        Reports come every 0.1 s of wall-clock time; with ``feed`` the loop keeps ticking
        with fresh inputs while it waits.
        """
        since = len(self.diagnostics) if since is None else since
        deadline = time.monotonic() + WAIT

        def found():
            return next((s for s in self.diagnostics[since:] if predicate(s)), None)

        while found() is None:
            if time.monotonic() > deadline:
                raise AssertionError(f'no report {what}; got {self.diagnostics[since:]}')
            if feed is not None:
                feed()
                self.step()
            self.executor.spin_once(timeout_sec=0.02)
        return found()


@pytest.fixture
def loop(ros):
    return Loop(ros)


def values_of(status: DiagnosticStatus) -> dict[str, str]:
    return {pair.key: pair.value for pair in status.values}


def test_waits_with_safe_control_until_every_input_arrived(loop):
    loop.feed(reference=1.0, model_output=0.4)
    out = loop.step()
    assert out['control'] == 0.25
    assert math.isnan(out['tracking_error'])
    assert (out['gain_y'], out['gain_r']) == (0.0, 0.0)
    assert loop.controller.state == 'waiting'
    loop.wait_status(lambda s: s.level == DiagnosticStatus.WARN and
                     'waiting for inputs: plant_output' in s.message, 'waiting for y')


def test_adapts_with_the_direct_law_each_tick(loop):
    law = Law()
    for y in (0.5, 0.6, 0.7):
        out = loop.fresh_step(r=1.0, y=y, y_m=0.4)
        expected = law.step(y, 1.0, 0.4, 0.01)
        assert out['control'] == expected.control
        assert out['tracking_error'] == expected.tracking_error
        assert (out['gain_y'], out['gain_r']) == (expected.gain_y, expected.gain_r)
    assert loop.controller.state == 'adapting'


def test_non_finite_samples_are_discarded_counted_and_reported(loop):
    law = Law()
    before = loop.fresh_step(r=1.0, y=0.5, y_m=0.4)
    law.step(0.5, 1.0, 0.4, 0.01)
    mark = len(loop.diagnostics)
    loop.feed(plant_output=math.nan, reference=math.inf)
    loop.feed(model_output=0.3)
    out = loop.step()
    expected = law.step(0.5, 1.0, 0.3, 0.01)
    assert out['control'] == expected.control
    assert all(math.isfinite(out[k]) for k in ('gain_y', 'gain_r', 'tracking_error'))
    inputs = {i.name: i for i in loop.controller.inputs}
    assert inputs['plant_output'].rejected == 1
    assert inputs['reference'].rejected == 1
    # The gains did not move: the tick had no fresh plant sample (the NaN was discarded),
    # and a held y must not drive the update.
    assert (out['gain_y'], out['gain_r']) == (before['gain_y'], before['gain_r'])
    status = loop.wait_status(lambda s: 'non-finite' in s.message, 'of discarded samples',
                              since=mark)
    assert status.level == DiagnosticStatus.WARN
    assert values_of(status)['plant_output.rejected'] == '1'


def test_stale_inputs_freeze_adaptation_report_error_and_recover(loop):
    for _ in range(3):
        out = loop.fresh_step()
    adapted = (out['gain_y'], out['gain_r'])
    # y goes silent; r and y_m keep coming. Stale once its sample is older than 0.05 s.
    stale_outputs = []
    for _ in range(8):
        loop.feed(reference=1.0, model_output=0.4)
        stale_outputs.append(loop.step())
    assert loop.controller.state == 'stale'
    frozen = [o for o in stale_outputs if o['control'] == 0.25]
    assert len(frozen) >= 3
    assert all((o['gain_y'], o['gain_r']) == (frozen[0]['gain_y'], frozen[0]['gain_r'])
               for o in frozen)
    status = loop.wait_status(lambda s: s.level == DiagnosticStatus.ERROR,
                              'of the stale input')
    assert 'plant_output' in status.message
    assert values_of(status)['stale_events'] == '1'
    out = loop.fresh_step()
    assert loop.controller.state == 'adapting'
    assert out['control'] != 0.25
    assert (out['gain_y'], out['gain_r']) != (frozen[0]['gain_y'], frozen[0]['gain_r'])
    assert adapted != (out['gain_y'], out['gain_r'])
    status = loop.wait_status(
        lambda s: s.level == DiagnosticStatus.OK, 'OK after the recovery',
        feed=lambda: loop.feed(reference=1.0, plant_output=0.5, model_output=0.4))
    assert values_of(status)['state'] == 'adapting'


def test_reset_service_restores_the_initial_gains(loop):
    for _ in range(3):
        loop.fresh_step()
    assert loop.controller.gains != (0.0, 0.0)
    client = loop.driver.create_client(Trigger, '/controller/reset')
    spin_until(loop.executor, client.service_is_ready, what='the reset service')
    future = client.call_async(Trigger.Request())
    spin_until(loop.executor, future.done, what='the reset response')
    assert future.result().success
    assert loop.controller.gains == (0.0, 0.0)


def test_gains_integrate_over_the_measured_interval_clamped_after_a_stall(ros):
    loop = Loop(ros, input_timeout=10.0)
    law = Law()
    loop.fresh_step()
    law.step(0.5, 1.0, 0.4, 0.01)
    # The next tick comes 1.5 periods after the last one: integrate over 0.015 s.
    loop.feed(reference=1.0, plant_output=0.5, model_output=0.4)
    ticks = loop.controller.ticks
    advance_clock(loop.executor, loop.driver, loop.controller, 25_000_000)
    assert loop.controller.ticks == ticks + 1
    expected = law.step(0.5, 1.0, 0.4, 0.015)
    assert loop.controller.gains == (expected.gain_y, expected.gain_r)
    # A stall of 0.5 s: the step is clamped to two periods, 0.02 s.
    loop.feed(reference=1.0, plant_output=0.5, model_output=0.4)
    advance_clock(loop.executor, loop.driver, loop.controller, 525_000_000)
    expected = law.step(0.5, 1.0, 0.4, 0.02)
    assert loop.controller.gains == (expected.gain_y, expected.gain_r)


# -- trigger: input ---------------------------------------------------------------------------

def delivered(loop):
    """Wait until every control the controller published has arrived; return the list."""
    controls = loop.driver.received['control']
    spin_until(loop.executor, lambda: len(controls) == loop.controller.ticks,
               what='the controls in flight')
    return controls


def set_time(loop, nanoseconds):
    """Set simulated time and wait until the controller's clock reads it."""
    def there():
        loop.driver.publish_time(nanoseconds)  # re-published: /clock is best effort
        return loop.controller.get_clock().now().nanoseconds == nanoseconds
    spin_until(loop.executor, there, what=f'the clock at {nanoseconds} ns')


def test_with_trigger_input_each_plant_sample_runs_a_tick_at_once(ros):
    loop = Loop(ros, trigger='input', initial_gain_y=0.5, initial_gain_r=1.0)
    set_time(loop, 105_000_000)  # between the grid points 0.10 and 0.11 s
    spin_until(loop.executor, lambda: loop.controller.ticks >= 1,
               what='the timer to tick while no plant sample has arrived')
    loop.feed(reference=1.0, model_output=0.5)
    controls = delivered(loop)
    ticks, count = loop.controller.ticks, len(controls)
    # The clock stands still, so no timer can fire: every tick from here is a sample's.
    for n, y in enumerate((0.2, 0.3, 0.4), start=1):
        loop.driver.publish('plant_output', y)
        spin_until(loop.executor, lambda: len(controls) >= count + n,
                   what=f'the control for sample {n}')
        assert controls[-1] == pytest.approx(0.5 * y + 1.0)  # u = k_y*y + k_r*r, at once
    assert loop.controller.ticks == ticks + 3
    status = {pair.key: pair.value for pair in loop.diagnostics[-1].values} \
        if loop.diagnostics else {}
    assert status.get('trigger', 'each plant_output sample') == 'each plant_output sample'


def test_with_trigger_input_the_timer_adds_no_tick_while_samples_are_on_time(ros):
    loop = Loop(ros, trigger='input', input_timeout=0.05)
    set_time(loop, 5_000_000)
    loop.feed(reference=1.0, model_output=0.5)
    controls = loop.driver.received['control']
    for step in range(1, 21):  # a plant sample every 5 ms (twice the rate): always on time
        set_time(loop, 5_000_000 * (step + 1))
        count = len(delivered(loop))
        loop.driver.publish('plant_output', 0.1 * step)
        spin_until(loop.executor, lambda: len(controls) > count, what=f'control {step}')
    ticks = loop.controller.ticks
    gains = loop.driver.received['controller/gain_y']
    assert gains[-1] != 0.0  # adapted over the measured intervals
    # ticks: the timer's while nothing had arrived (at most one, at 0.01 s) and one per sample
    assert ticks - 20 in (0, 1), ticks


def test_with_trigger_input_the_watchdog_still_runs_on_time(ros):
    loop = Loop(ros, trigger='input', input_timeout=0.05, safe_control=0.25)
    set_time(loop, 5_000_000)
    loop.feed(reference=1.0, model_output=0.5, plant_output=0.3)
    controls = loop.driver.received['control']
    # the plant goes silent: the timer's ticks take over once its sample is overdue, and
    # after input_timeout the controller publishes safe_control
    ticks = loop.controller.ticks
    for tick in range(1, 12):
        set_time(loop, tick * PERIOD_NS)
    spin_until(loop.executor, lambda: controls and controls[-1] == 0.25,
               what='safe_control after input_timeout')
    assert loop.controller.ticks > ticks  # the timer's ticks, with no new sample


def test_trigger_input_runs_on_its_own_ticks_samples_in_lockstep_and_a_bad_one_is_refused(ros):
    # trigger input in lockstep: tick k waits for the samples of tick k (its first tick too)
    node = ros.node(ControllerNode(context=ros.context, parameter_overrides=sim_params(
        lockstep=True, trigger='input')))
    assert node.same_tick and node.lockstep
    with pytest.raises(Exception, match="'trigger' = 'sample' is invalid: must be one of"):
        ControllerNode(context=ros.context, parameter_overrides=sim_params(trigger='sample'))


# -- leakage and the explicit Euler step ------------------------------------------------------

def test_sigma_leakage_the_euler_step_makes_unstable_is_refused(ros):
    # each tick multiplies the gains by 1 - leakage_gain/rate_hz: |.| >= 1 from 2*rate_hz on
    with pytest.raises(ParameterError, match=r"'leakage_gain' = 200.0 is invalid: must be < "
                                             r'2\*rate_hz = 200 with sigma leakage'):
        ControllerNode(context=ros.context, parameter_overrides=sim_params(
            rate_hz=100.0, leakage='sigma', leakage_gain=200.0))
    loop = Loop(ros, leakage='sigma', leakage_gain=150.0)
    (result,) = loop.controller.set_parameters([Parameter('leakage_gain', value=250.0)])
    assert not result.successful and '2*rate_hz = 200' in result.reason
    (result,) = loop.controller.set_parameters([Parameter('rate_hz', value=50.0)])
    assert not result.successful and '2*rate_hz = 100' in result.reason
    (result,) = loop.controller.set_parameters([Parameter('leakage', value='e_modification')])
    assert result.successful  # e-modification's step depends on |e|: a WARN at runtime


def test_an_excitation_window_longer_than_the_monitor_keeps_is_refused(ros):
    # the window keeps a regressor per tick: a window of 1e300 s once made np.zeros raise out
    # of the parameter callback (the executor's spin ended); now a refusal names the rule
    with pytest.raises(ParameterError, match=r"'excitation_window' = 1e\+300 is invalid: must "
                                             r'be at most 1000000 ticks long: 10000 s at '
                                             r'rate_hz = 100'):
        ControllerNode(context=ros.context, parameter_overrides=sim_params(
            rate_hz=100.0, excitation_window=1e300))
    loop = Loop(ros, excitation_window=2000.0)  # 200,000 ticks at 100 Hz
    (result,) = loop.controller.set_parameters([Parameter('excitation_window', value=1e300)])
    assert not result.successful and '10000 s at rate_hz = 100' in result.reason
    assert loop.controller.get_parameter('excitation_window').value == 2000.0
    (result,) = loop.controller.set_parameters([Parameter('rate_hz', value=1000.0)])
    assert not result.successful and '1000 s at rate_hz = 1000' in result.reason
    (result,) = loop.controller.set_parameters([Parameter('excitation_window', value=10000.0)])
    assert result.successful  # the longest window at 100 Hz


def test_e_modification_warns_while_its_euler_step_is_unstable(ros):
    loop = Loop(ros, leakage='e_modification', leakage_gain=1000.0, gain_y_min=-5.0,
                gain_y_max=5.0, gain_r_min=-5.0, gain_r_max=5.0)  # bounded: no divergence
    # |e| = 0.5 at 100 Hz: leakage_gain*|e|/rate_hz = 5 > 2
    status = loop.wait_status(
        lambda s: s.level == DiagnosticStatus.WARN and 'e_modification' in s.message,
        'the e-modification WARN', feed=lambda: loop.feed(
            reference=1.0, plant_output=0.9, model_output=0.4))
    assert 'leakage_gain*|e|/rate_hz = 5 > 2' in status.message
    loop.wait_status(lambda s: s.level == DiagnosticStatus.OK, 'OK once |e| is small',
                     feed=lambda: loop.feed(reference=1.0, plant_output=0.4, model_output=0.4))


# -- adapt: fixed gains from the start, one flag with ~/set_adaptation ------------------------

def set_adaptation(loop, data):
    """Call ``~/set_adaptation``; return the response."""
    client = loop.driver.create_client(SetBool, '/controller/set_adaptation')
    spin_until(loop.executor, client.service_is_ready, what='the set_adaptation service')
    future = client.call_async(SetBool.Request(data=data))
    spin_until(loop.executor, future.done, what='the set_adaptation response')
    return future.result()


def adapt_parameter(loop):
    return loop.controller.get_parameter('adapt').value


def frozen_report(loop):
    """Wait for the OK report of frozen adaptation while the loop ticks; return it."""
    return loop.wait_status(
        lambda s: s.level == DiagnosticStatus.OK and values_of(s)['state'] == 'frozen',
        'of frozen adaptation', feed=lambda: loop.feed(reference=1.0, plant_output=0.5,
                                                       model_output=0.4))


def test_adapt_false_runs_with_the_initial_gains_fixed_from_the_start(ros):
    loop = Loop(ros, adapt=False, initial_gain_y=0.3, initial_gain_r=0.8)
    assert adapt_parameter(loop) is False
    for y in (0.5, 0.9, -0.2, 1.4):
        out = loop.fresh_step(r=1.0, y=y, y_m=0.4)
        assert (out['gain_y'], out['gain_r']) == (0.3, 0.8)
        assert out['control'] == 0.3 * y + 0.8 * 1.0  # the fixed-gain controller
        assert out['tracking_error'] == y - 0.4
    assert loop.controller.state == 'frozen' and not loop.controller.adapting
    status = frozen_report(loop)
    assert 'adaptation frozen (adapt: false' in status.message
    assert values_of(status)['adaptation'] == 'frozen (adapt: false)'
    assert loop.controller.gains == (0.3, 0.8)


def test_the_adapt_parameter_and_set_adaptation_are_one_flag(ros):
    loop = Loop(ros)
    for _ in range(2):
        out = loop.fresh_step()
    adapted = (out['gain_y'], out['gain_r'])
    # the service sets the parameter ...
    response = set_adaptation(loop, False)
    assert response.success and 'frozen' in response.message
    assert adapt_parameter(loop) is False
    frozen = [loop.fresh_step(y=0.5 + 0.1 * k) for k in range(3)]
    assert all((o['gain_y'], o['gain_r']) == adapted for o in frozen)
    assert loop.controller.state == 'frozen'
    by_service = frozen_report(loop)
    # ... the parameter resumes what the service froze ...
    (result,) = loop.controller.set_parameters([Parameter('adapt', value=True)])
    assert result.successful
    out = loop.fresh_step()
    assert loop.controller.state == 'adapting' and (out['gain_y'], out['gain_r']) != adapted
    # ... and freezes it again, reported the same way; the service resumes it
    (result,) = loop.controller.set_parameters([Parameter('adapt', value=False)])
    assert result.successful
    held = loop.fresh_step()
    assert loop.fresh_step()['gain_y'] == held['gain_y']
    by_parameter = frozen_report(loop)
    assert by_parameter.message == by_service.message
    assert values_of(by_parameter)['adaptation'] == values_of(by_service)['adaptation']
    response = set_adaptation(loop, True)
    assert response.success and response.message == 'adaptation resumed'
    assert adapt_parameter(loop) is True
    assert loop.fresh_step()['gain_y'] != held['gain_y']
    assert loop.controller.state == 'adapting'


def test_adapt_false_on_the_nodes_is_the_offline_loop_bit_for_bit():
    table = {'controller': {'adapt': False, 'initial_gain_y': -0.5, 'initial_gain_r': 1.1}}
    columns = run_nodes(table, duration=1.0, rate_hz=500.0).columns
    assert np.all(columns['gain_y'] == -0.5) and np.all(columns['gain_r'] == 1.1)
    offline = simulate(scenario_from_parameters(table, 1.0, 500.0)[0])
    for name, values in columns.items():
        assert np.array_equal(values, offline[name]), name
