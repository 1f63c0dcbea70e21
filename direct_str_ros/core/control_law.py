"""
Which law the controller runs, and when its tick runs: the choices both laws share.

``law`` is ``mrac`` (the lesson's direct adaptive law, :mod:`.adaptive_law`) or
``direct_str`` (the direct self-tuning regulator of Astrom and Wittenmark, :mod:`.direct_str`);
both run on the same node, topics and loops. ``trigger`` is ``timer`` (the tick of ``k`` uses
the samples of tick ``k - 1``: one sample of delay on every edge) or ``input`` (the tick runs
on the plant's sample: the control of tick ``k`` is computed from the plant output of tick
``k``, as the self-tuner of the book does; in lockstep the clock gates on it in that order).

:data:`CONTROL_LAWS` is the registry the controller node builds its law from: by name, how
the law's configuration is built from the parameter values and how its controller (the law
interface, :mod:`.law_interface`) is made from it.
"""

from dataclasses import dataclass, fields
from typing import Any, Callable, Mapping, NamedTuple, Optional

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig, ANTI_WINDUPS, LEAKAGES
from direct_str_ros.core.controller import (AdaptiveController, common_config,
                                            MAX_EXCITATION_WINDOW_TICKS)
from direct_str_ros.core.direct_str import (design_rate_advice, DirectStrConfig, MAX_STR_DELAY,
                                            MAX_STR_ORDER)
from direct_str_ros.core.law_interface import ConfigMaker, LawController
from direct_str_ros.core.self_tuning_controller import self_tuner_config, SelfTunerLaw
from direct_str_ros.core.validation import ParameterError


class ControlLaw(NamedTuple):
    """How the controller node builds one law."""

    #: ``configure(make, values)``: the law's configuration from the parameter values (see
    #: :data:`~.law_interface.ConfigMaker`); raises ParameterError naming a broken rule
    configure: Callable[[ConfigMaker, Mapping[str, Any]], Any]
    #: ``create(config, period)``: the law's controller; ``reconfigure(config, period)``
    #: on it uses new settings
    create: Callable[[Any, float], LawController]
    #: whether it publishes an estimate (``~/parameters`` and ``~/prediction_error``)
    publishes_estimate: bool
    #: whether what it learns is a model of the sample period it was learned at (a
    #: discrete-time estimate), so that the period cannot change under it
    learns_at_one_rate: bool
    #: ``advice(values)``: a warning for the operator about the parameter values (they are
    #: valid, but unlikely to be meant; ``rate_hz`` among them), or None
    advice: Callable[[Mapping[str, Any]], Optional[str]] = lambda values: None


#: The laws by name, in the order of ``law``'s options and the loops' indices.
CONTROL_LAWS = {
    'mrac': ControlLaw(common_config, AdaptiveController, False, False),
    'direct_str': ControlLaw(self_tuner_config, SelfTunerLaw, True, True, design_rate_advice),
}
#: ``law`` options, and their index in the loops.
LAWS = tuple(CONTROL_LAWS)
MRAC, DIRECT_STR = LAWS.index('mrac'), LAWS.index('direct_str')
#: ``trigger`` options.
TRIGGERS = ('timer', 'input')
#: The constants of the code the laws' rules in ``nodes/schema/controller.yaml`` name
#: (``{NAME}``), besides the shell's own.
RULE_CONSTANTS = {
    'LAWS': list(LAWS), 'TRIGGERS': list(TRIGGERS), 'LEAKAGES': list(LEAKAGES),
    'ANTI_WINDUPS': list(ANTI_WINDUPS), 'MAX_STR_ORDER': MAX_STR_ORDER,
    'MAX_STR_DELAY': MAX_STR_DELAY, 'MAX_EXCITATION_WINDOW_TICKS': MAX_EXCITATION_WINDOW_TICKS}


@dataclass(frozen=True)
class ControlLawConfig:
    """The controller's law and trigger; field names are the controller's parameter names."""

    law: str = 'mrac'
    trigger: str = 'timer'

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        if self.law not in CONTROL_LAWS:
            raise ParameterError('law', self.law, f'must be one of {list(CONTROL_LAWS)}')
        if self.trigger not in TRIGGERS:
            raise ParameterError('trigger', self.trigger, f'must be one of {list(TRIGGERS)}')

    @property
    def index(self) -> int:
        """Return :data:`MRAC` or :data:`DIRECT_STR`."""
        return LAWS.index(self.law)

    @property
    def same_tick(self) -> bool:
        """Return whether the control of a tick uses that tick's plant output."""
        return self.trigger == 'input'


#: The configuration of each law's own parameters (declared with either law: the other
#: ignores them), but for :data:`SHARED_FIELDS`.
OWN_CONFIGS = {'mrac': AdaptiveLawConfig, 'direct_str': DirectStrConfig}
#: What both laws use of those: one ``sign_b`` (adaptive_law's parameter), and ``adapt``,
#: which freezes either.
SHARED_FIELDS = ('sign_b', 'adapt')


def ignored_by(law: str) -> dict[str, str]:
    """
    Return the parameters of the other laws that ``law`` does not use, with their law.

    :param law: one of :data:`LAWS`
    :return: ``{parameter: the law it belongs to}``, in the configurations' order
    """
    return {field.name: other for other, config in OWN_CONFIGS.items() if other != law
            for field in fields(config) if field.name not in SHARED_FIELDS}
