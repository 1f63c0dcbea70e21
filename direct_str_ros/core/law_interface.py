"""
What every control law's controller does for the controller node: the law interface.

The node runs whichever law ``law`` names through :class:`LawController` alone: it builds the
law's configuration and controller through the registry of :mod:`.control_law`, calls
:meth:`~LawController.tick` with fresh inputs and :meth:`~LawController.hold` with the safe
control, and asks the controller for everything that differs between the laws: the values
the lesson's first-order topics carry (``gains``, ``excitation``; NaN where a law has none),
the estimate it publishes (``estimate_names``/``estimate_values``, empty for none), the
values the divergence watch looks at, what ``~/reset`` and ``~/set_adaptation`` answer, what
the gain store keeps, and its health checks as plain data (:class:`HealthCheck`, with a
level of :data:`OK`, :data:`WARN` or :data:`ERROR`), which the node turns into its
``/diagnostics`` status. No rclpy here.
"""

from typing import Any, Callable, NamedTuple, Protocol, Sequence

#: A health check's level: diagnostic_msgs' OK, WARN and ERROR.
OK, WARN, ERROR = 0, 1, 2
#: What happened to what a law learns at a tick (:attr:`LawTick.adaptation`): updated, kept
#: (adaptation frozen, or no step), or its update discarded (it would have made a value
#: non-finite; the node counts and reports it).
ADAPTED, FROZEN, DISCARDED = range(3)
#: Builds a configuration dataclass from the parameter values: ``make(cls, **given)`` (the
#: node passes :func:`~direct_str_ros.nodes.parameter_schema.config_from` over its values);
#: a law's ``configure`` in :data:`~.control_law.CONTROL_LAWS` builds its configuration so.
ConfigMaker = Callable[..., Any]


class LawTick(NamedTuple):
    """What one tick of a law's controller produced."""

    control: float
    #: how the control was limited (:func:`~.control_limits.limit_control`)
    saturation: int
    #: :data:`ADAPTED`, :data:`FROZEN` or :data:`DISCARDED`
    adaptation: int
    #: the estimator's prediction error, NaN for a law without one (or no estimation)
    prediction_error: float


class HealthCheck(NamedTuple):
    """One fault a law's controller reports: its key, level and message."""

    key: str
    level: int
    message: str
    #: the message also explains a divergence (appended to the ``diverging`` message)
    explains_divergence: bool = False


class LawController(Protocol):
    """
    A law's controller as the node runs it; :data:`~.control_law.CONTROL_LAWS` builds it.

    ``common`` is the part every law is configured with (the actuator limits,
    ``safe_control``, ``adapt``: a :class:`~.controller.ControllerConfig`, not imported here,
    since the laws' files import this one); ``last_control`` the control last published;
    ``gains`` the lesson's ``(k_y, k_r)`` (NaN for a law without them); ``excitation`` the
    excitation window's level (NaN if not computed); ``prediction_error`` that of the last
    tick (NaN if none).
    """

    common: Any
    last_control: float
    gains: tuple[float, float]
    excitation: float
    prediction_error: float
    #: the labels of the estimate published on ``~/parameters`` (empty: nothing published)
    estimate_names: tuple[str, ...]

    def reconfigure(self, config: Any, period: float) -> None:
        """Use new settings (what was learned is kept)."""

    def tick(self, y: float, r: float, y_m: float, dt: float, fresh: bool,
             new_sample: bool) -> LawTick:
        """Run one tick with inputs ready (``fresh``: not a held plant sample)."""

    def hold(self, u: float) -> None:
        """Record a control published without the law (safe control)."""

    def reset(self) -> str:
        """Return to the initial values; say to what, for ``~/reset``."""

    def estimate_values(self) -> list[float]:
        """Return the values published on ``~/parameters`` (``estimate_names``)."""

    def watched(self) -> list[tuple[str, float]]:
        """Return the learned values the divergence watch looks at, by name."""

    def frozen_at(self) -> str:
        """Say what adaptation is frozen at, for ``~/set_adaptation``."""

    def key_values(self) -> list[tuple[str, str]]:
        """Return the law's values for ``/diagnostics``."""

    def health(self, active: bool, running: bool, error: float,
               period: float) -> list[HealthCheck]:
        """Return the law's faults (``running``: active, with inputs, adapting or frozen)."""

    def store_settings(self, key: str) -> Any:
        """Return the settings what is learned belongs to (:mod:`~.nodes.gain_store`)."""

    def learned(self) -> tuple:
        """Return what the gain store saves."""

    def resume(self, values: Sequence[Any]) -> str:
        """Resume what the gain store read; say what, for the log."""
