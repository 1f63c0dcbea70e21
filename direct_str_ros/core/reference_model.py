"""The stable reference model ``dy_m/dt = a_m*y_m + b_m*r`` that the plant should follow."""

from dataclasses import dataclass

from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.validation import ParameterError, require_finite


@dataclass(frozen=True)
class ReferenceModelConfig:
    """Configuration of the reference model; field names are its node's parameter names."""

    a_m: float = -1.5
    b_m: float = 1.5
    initial_output: float = 0.0

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        a_m = require_finite('a_m', self.a_m)
        if a_m >= 0.0:
            raise ParameterError(
                'a_m', self.a_m, 'must be < 0 (the reference model must be stable)')
        object.__setattr__(self, 'a_m', a_m)
        object.__setattr__(self, 'b_m', require_finite('b_m', self.b_m))
        object.__setattr__(
            self, 'initial_output', require_finite('initial_output', self.initial_output))


class ReferenceModel:
    """
    State of the reference model, advanced exactly with the command held over each step.

    :param config: the model's coefficients and initial output
    """

    def __init__(self, config: ReferenceModelConfig) -> None:
        self._config = config
        self._output = config.initial_output

    @property
    def config(self) -> ReferenceModelConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def output(self) -> float:
        """Return the current model output ``y_m``."""
        return self._output

    def reconfigure(self, config: ReferenceModelConfig) -> None:
        """
        Use new coefficients from now on; the current output is kept.

        :param config: the new configuration (its ``initial_output`` applies at the next reset)
        """
        self._config = config

    def reset(self) -> None:
        """Return the output to the configured initial output."""
        self._output = self._config.initial_output

    def advance(self, r: float, h: float) -> float:
        """
        Hold the command ``r`` for ``h`` seconds and return the new model output.

        :param r: the reference command, held over the step
        :param h: the step length in seconds, >= 0
        :return: the model output at the end of the step
        """
        self._output = zoh_step(self._config.a_m, self._config.b_m, self._output, r, h)
        return self._output
