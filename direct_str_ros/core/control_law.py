"""
Which law the controller runs, and when its tick runs: the choices both laws share.

``law`` is ``mrac`` (the lesson's direct adaptive law, :mod:`.adaptive_law`) or
``direct_str`` (the direct self-tuning regulator of Astrom and Wittenmark, :mod:`.direct_str`);
both run on the same node, topics and loops. ``trigger`` is ``timer`` (the tick of ``k`` uses
the samples of tick ``k - 1``: one sample of delay on every edge) or ``input`` (the tick runs
on the plant's sample: the control of tick ``k`` is computed from the plant output of tick
``k``, as the self-tuner of the book does; in lockstep the clock gates on it in that order).
"""

from dataclasses import dataclass

from direct_str_ros.core.validation import ParameterError

#: ``law`` options, and their index in the loops.
LAWS = ('mrac', 'direct_str')
MRAC, DIRECT_STR = range(len(LAWS))
#: ``trigger`` options.
TRIGGERS = ('timer', 'input')


@dataclass(frozen=True)
class ControlLawConfig:
    """The controller's law and trigger; field names are the controller's parameter names."""

    law: str = 'mrac'
    trigger: str = 'timer'

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        if self.law not in LAWS:
            raise ParameterError('law', self.law, f'must be one of {list(LAWS)}')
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
