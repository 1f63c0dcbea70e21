"""
The law interface: every law implements it, the node names no law, a third law needs no node.

The controller node builds its law through ``core/control_law.CONTROL_LAWS`` and runs it
through ``core/law_interface.LawController`` only. The tests check that each registered law
has every member of the interface, that ``nodes/controller_node.py`` names no law and imports
none of the laws' modules, and that a law registered in the core alone (here, by the test: a
fixed proportional controller) runs on the unchanged node, with its control, its health
check, its key-values and its ``~/reset`` answer as the law says.
"""

import ast
import inspect
import math
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from direct_str_ros.core import control_law
from direct_str_ros.core.control_law import CONTROL_LAWS, ControlLaw, ControlLawConfig
from direct_str_ros.core.controller import common_config, ControllerConfig, GainSettings
from direct_str_ros.core.law_interface import (
    FROZEN, HealthCheck, LawController, LawTick, WARN)
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes import controller_node
from helpers import spin_until
import pytest
from std_srvs.srv import Trigger
from test_controller_node import Loop, values_of


def make(cls, **given):
    """Build a configuration from its defaults (what config_from does with no values set)."""
    return cls(**given)


def interface_methods():
    """Return the interface's methods by name, with their signatures."""
    return {name: inspect.signature(function)
            for name, function in inspect.getmembers(LawController, inspect.isfunction)
            if not name.startswith('_')}


@pytest.mark.parametrize('name', sorted(CONTROL_LAWS))
def test_every_registered_law_has_every_member_of_the_interface(name):
    law = CONTROL_LAWS[name]
    controller = law.create(law.configure(make, {'rate_hz': 10.0}), 0.1)
    for attribute in LawController.__annotations__:
        assert hasattr(controller, attribute), f'{name}: no {attribute}'
    assert isinstance(controller.common, ControllerConfig)
    assert len(controller.gains) == 2 and isinstance(controller.estimate_names, tuple)
    assert bool(controller.estimate_names) == law.publishes_estimate
    for method, signature in interface_methods().items():
        assert list(inspect.signature(getattr(type(controller), method)).parameters) == \
            list(signature.parameters), f'{name}.{method}'
    tick = controller.tick(0.5, 1.0, 0.4, 0.1, True, True)
    assert isinstance(tick, LawTick) and tick.control == controller.last_control
    assert len(controller.estimate_values()) == len(controller.estimate_names)
    checks = controller.health(True, True, 0.1, 0.1)
    assert all(isinstance(check, HealthCheck) and check.level in (0, 1, 2) for check in checks)
    assert isinstance(controller.reset(), str) and isinstance(controller.frozen_at(), str)
    controller.hold(0.25)
    assert controller.last_control == 0.25


def test_the_controller_node_names_no_law_and_imports_none_of_their_modules():
    tree = ast.parse(Path(controller_node.__file__).read_text())
    strings = {node.value for node in ast.walk(tree)
               if isinstance(node, ast.Constant) and isinstance(node.value, str)}
    assert not strings & set(CONTROL_LAWS)  # no comparison with a law's name
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    laws_modules = {function.__module__ for law in CONTROL_LAWS.values()
                    for function in (law.configure, law.create)}
    assert laws_modules == {'direct_str_ros.core.controller',
                            'direct_str_ros.core.self_tuning_controller'}
    assert not imported & laws_modules


#: The third law's gain, and the error above which it WARNs.
GAIN, LARGE_ERROR = 2.0, 0.5


class ProportionalLaw:
    """A law that learns nothing: ``u = GAIN * (r - y)``, limited as every law's control."""

    gains = (math.nan, math.nan)
    excitation = prediction_error = math.nan
    estimate_names = ()

    def __init__(self, config: ControllerConfig, period: float) -> None:
        self.common, self.last_control = config, config.safe_control
        self._offset = math.nan

    def reconfigure(self, config, period):
        self.common = config

    def tick(self, y, r, y_m, dt, fresh, new_sample):
        limits = self.common.limits
        self._offset = r - y
        self.last_control = min(max(GAIN * (r - y), limits.control_min), limits.control_max)
        return LawTick(self.last_control, 0, FROZEN, math.nan)

    def hold(self, u):
        self.last_control = u

    def reset(self):
        return f'nothing to reset: u = {GAIN:g} (r - y)'

    def estimate_values(self):
        return []

    def watched(self):
        return []

    def frozen_at(self):
        return f'the gain {GAIN:g}'

    def key_values(self):
        return [('gain', f'{GAIN:g}'), ('offset', f'{self._offset:.6g}')]

    def health(self, active, running, error, period):
        if running and abs(self._offset) > LARGE_ERROR:
            return [HealthCheck('offset', WARN, f'large offset {self._offset:g}')]
        return []

    def store_settings(self, key):
        return GainSettings(1, GAIN, GAIN, key)

    def learned(self):
        return (GAIN, GAIN)

    def resume(self, values):
        return 'nothing'


@pytest.fixture
def proportional(monkeypatch):
    """Register the third law in the core's registry (the node is not touched)."""
    monkeypatch.setitem(CONTROL_LAWS, 'proportional',
                        ControlLaw(common_config, ProportionalLaw, False, False))
    assert control_law.CONTROL_LAWS['proportional'].create is ProportionalLaw


def test_an_unregistered_law_is_refused_naming_the_registered_ones():
    with pytest.raises(ParameterError, match=r"'law' = 'proportional' is invalid: must be one "
                                             r"of \['mrac', 'direct_str'\]"):
        ControlLawConfig('proportional')


def test_a_third_law_registered_in_the_core_alone_runs_on_the_node(ros, proportional):
    loop = Loop(ros, law='proportional', control_max=1.5)
    for r, y in ((1.0, 0.5), (1.0, 0.9), (2.0, 0.1)):
        out = loop.fresh_step(r=r, y=y, y_m=0.4)
        assert out['control'] == min(GAIN * (r - y), 1.5)  # the law's, limited to control_max
        assert out['tracking_error'] == y - 0.4
        assert math.isnan(out['gain_y']) and math.isnan(out['gain_r'])
    assert loop.controller.state == 'adapting'
    # its health check and key-values reach /diagnostics through the node's report
    status = loop.wait_status(lambda s: s.level == DiagnosticStatus.WARN and
                              'large offset 1.9' in s.message, "the law's WARN")
    values = values_of(status)
    assert (values['law'], values['gain'], values['offset']) == ('proportional', '2', '1.9')
    assert values['excitation'] == 'nan'
    # and ~/reset answers with the law's message
    client = loop.driver.create_client(Trigger, '/controller/reset')
    spin_until(loop.executor, client.service_is_ready, what='the reset service')
    future = client.call_async(Trigger.Request())
    spin_until(loop.executor, future.done, what='the reset response')
    assert future.result().success
    assert future.result().message == 'nothing to reset: u = 2 (r - y)'
