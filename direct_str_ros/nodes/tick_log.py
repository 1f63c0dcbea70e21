"""
Per-tick wall-clock timings of a node, kept in preallocated arrays for the benchmark.

Each tick records the monotonic time at which the tick's timer callback started, the time
at which it had published, the value of one output it published (by default the node's
first: the plant's ``plant_output``, the controller's ``control``) and the input values it
used.
``time.monotonic_ns`` is one clock for every process on the machine, so the logs of nodes in
separate processes can be joined (sensor-to-actuation latency). Recording costs a few
hundred nanoseconds a tick and is off unless a node's ``timing_log`` parameter names a file.
"""

from pathlib import Path
from typing import Optional, Sequence

import numpy as np


class TickLog:
    """
    Timings of up to ``capacity`` ticks; later ticks are counted but not stored.

    :param inputs: the names of the node's input topics, one column each
    :param capacity: the number of ticks stored
    :param output: the name of the output topic recorded, saved with the log
    """

    def __init__(self, inputs: Sequence[str], capacity: int = 1 << 20,
                 output: str = '') -> None:
        self.inputs = tuple(inputs)
        self.output_name = output
        self.started_ns = np.zeros(capacity, dtype=np.int64)
        self.published_ns = np.zeros(capacity, dtype=np.int64)
        self.output = np.zeros(capacity)
        self.used = np.zeros((capacity, len(self.inputs)))
        self.count = 0
        self.dropped = 0
        #: CPU time spent in the node's callbacks (thread time), nanoseconds
        self.callback_cpu_ns = 0

    def record(self, started_ns: int, published_ns: int, output: float,
               used: Sequence[Optional[float]]) -> None:
        """
        Record one tick.

        :param started_ns: monotonic time at which the tick's callback started
        :param published_ns: monotonic time after the tick's publications
        :param output: the value published on the recorded output
        :param used: the input values used, None for an input not received yet
        """
        index = self.count
        if index >= self.started_ns.size:
            self.dropped += 1
            return
        self.started_ns[index] = started_ns
        self.published_ns[index] = published_ns
        self.output[index] = output
        for column, value in enumerate(used):
            self.used[index, column] = np.nan if value is None else value
        self.count = index + 1

    def save(self, path: Path, **metadata: float) -> None:
        """
        Write the recorded ticks and ``metadata`` to a ``.npz`` file.

        :param path: the file
        :param metadata: scalars stored beside the arrays (rate, offsets, CPU time, ...)
        """
        n = self.count
        np.savez(path, started_ns=self.started_ns[:n], published_ns=self.published_ns[:n],
                 output=self.output[:n], used=self.used[:n], inputs=np.array(self.inputs),
                 output_name=np.array(self.output_name),
                 dropped=self.dropped, callback_cpu_ns=self.callback_cpu_ns,
                 **{key: np.array(value) for key, value in metadata.items()})


def load(path: Path) -> dict[str, np.ndarray]:
    """
    Read a file written by :meth:`TickLog.save`.

    :param path: the file
    :return: its arrays by name
    """
    with np.load(path) as data:
        return {key: data[key] for key in data.files}
