"""
A run's results file: the CSV table and the summary numbers, streamed or from whole columns.

A run's rows are streamed (:class:`ResultsStream`): each row goes to the CSV as it completes,
the summary (RMS error, final gains, divergence) is accumulated on the way, and only a
decimated copy (at most :data:`PLOT_POINTS` rows) is kept for the figure, so memory stays
flat for any duration. A run diverges when a published value stops being finite or exceeds
:data:`~direct_str_ros.core.divergence.DIVERGENCE_LIMIT` in magnitude; that is a result,
reported with its time, not an error. A measurement the plant's channel lost
(``measurement_dropout``: NaN on ``plant_output``) is missing, not divergent: it is counted
and left out of the RMS; from the divergence on, a NaN output is the divergence's, not a lost
measurement, and is not counted.

Writing is checked: a CSV that cannot be written (a full disk) raises :class:`OSError` naming
the ``.partial`` file, which is then already removed, so it does not keep the disk full.
Without rclpy: the lockstep clock node writes its results file with it, and
:mod:`~direct_str_ros.tools.results` draws the figure.
"""

from collections import deque
import csv
import math
import os
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from direct_str_ros.core.control_law import CONTROL_LAWS
from direct_str_ros.core.divergence import diverged, DIVERGENCE_LIMIT, first_divergence
from direct_str_ros.core.tracking_metrics import rms_after, rms_of_squares
from direct_str_ros.offline.sampled_loop import BASE_COLUMNS, COLUMNS
import numpy as np

#: The figure is drawn from at most this many rows, evenly spaced.
PLOT_POINTS = 20000
#: The topics whose samples make a row (with the time and the tracking error computed).
ROW_TOPICS = {'reference': 'reference', 'plant_output': 'plant_output',
              'model_output': 'model_output', 'control': 'control',
              'controller/gain_y': 'gain_y', 'controller/gain_r': 'gain_r'}
#: The self-tuner's row: its estimate and ``t0`` come as one array on this topic.
PARAMETERS_TOPIC = 'controller/parameters'
STR_ROW_TOPICS = {topic: column for topic, column in ROW_TOPICS.items()
                  if not topic.startswith('controller/')}


def law_row_topics(law: str) -> list[str]:
    """
    Return the topics whose samples make a row of a run of a control law.

    :param law: a name of :data:`~direct_str_ros.core.control_law.CONTROL_LAWS`: a law that
        publishes an estimate gives it on one array, the lesson's law its gains on two topics
    :return: the topics; :data:`PARAMETERS_TOPIC` carries an array
    """
    if CONTROL_LAWS[law].publishes_estimate:
        return [*STR_ROW_TOPICS, PARAMETERS_TOPIC]
    return list(ROW_TOPICS)


def row_topics(columns: Sequence[str]) -> list[str]:
    """
    Return the topics whose samples make a row of ``columns``.

    :param columns: the run's columns (the lesson's law's, or a self-tuner's)
    :return: the topics; :data:`PARAMETERS_TOPIC` carries an array
    """
    return law_row_topics('mrac' if 'gain_y' in columns else 'direct_str')


def law_columns(columns: Sequence[str]) -> tuple[str, ...]:
    """
    Return the columns of the law's parameters: those after the common ones.

    :param columns: the run's columns
    :return: ``('gain_y', 'gain_r')`` or a self-tuner's ``('r0', ..., 's0', ..., 't0')``
    """
    return tuple(columns[len(BASE_COLUMNS):])


def partial_path(path: Path) -> Path:
    """
    Return the file a result is written to before it is renamed to ``path``.

    :param path: the result
    :return: ``path`` + ``.partial``
    """
    return path.with_name(path.name + '.partial')


def _cell(value: float) -> str:
    return repr(float(value))


def _reported(value: float) -> Optional[float]:
    """Return the RMS as a summary reports it: a finite number, or None."""
    return value if math.isfinite(value) else None


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """
    Write a run's columns as CSV, every value with full double precision.

    :param path: the file to write
    :param columns: one array per column, in the run's order (the lesson's
        :data:`~direct_str_ros.offline.sampled_loop.COLUMNS`, or a self-tuner's)
    """
    names = tuple(columns)
    with open(path, 'w', newline='', encoding='utf-8') as file:
        writer = csv.writer(file, lineterminator='\n')
        writer.writerow(names)
        for row in zip(*(columns[name] for name in names)):
            writer.writerow([_cell(value) for value in row])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """
    Read a CSV written by :func:`write_csv` or :class:`ResultsStream`.

    :param path: the file
    :return: one array per column
    """
    with open(path, newline='', encoding='utf-8') as file:
        rows = list(csv.reader(file))
    header, body = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {name: body[:, index] for index, name in enumerate(header)}


class RowAssembler:
    """
    Joins the samples of the row's topics (:func:`row_topics`), arriving topic by topic.

    :param period_ns: the sample period in nanoseconds (row k has time ``k * period_ns / 1e9``)
    :param on_row: called with each complete row, in the order of ``columns``
    :param columns: the run's columns (default: the lesson's law's)
    """

    def __init__(self, period_ns: int, on_row: Callable[[tuple], None],
                 columns: Sequence[str] = COLUMNS) -> None:
        self._period_ns = period_ns
        self._on_row = on_row
        self._columns = tuple(columns)
        self._law = law_columns(columns)
        self._pending: dict[str, deque[Any]] = {topic: deque() for topic in row_topics(columns)}
        self._empty = len(self._pending)  # topics with no sample waiting: no row until 0
        self._next = 0

    def offer(self, topic: str, index: int, value: Any) -> None:
        """
        Take sample ``index`` (from 0) of ``topic``; emit every row that is now complete.

        :param topic: the topic (others are ignored)
        :param index: the sample's index on its topic
        :param value: the sample (a sequence on :data:`PARAMETERS_TOPIC`)
        """
        queue = self._pending.get(topic)
        if queue is None:
            return
        if not queue:
            self._empty -= 1
        queue.append(value)
        while not self._empty:
            values = {}
            for name, queue in self._pending.items():
                sample = queue.popleft()
                if not queue:
                    self._empty += 1
                if name == PARAMETERS_TOPIC:
                    values.update(zip(self._law, sample))
                else:
                    values[ROW_TOPICS[name]] = sample
            self._next += 1
            values['time'] = self._next * self._period_ns / 1e9
            values['tracking_error'] = values['plant_output'] - values['model_output']
            self._on_row(tuple(values.get(name, math.nan) for name in self._columns))


def summarize_columns(columns: dict[str, np.ndarray], rms_from: float) -> dict[str, Any]:
    """
    Return the summary numbers of a whole run's columns, by the rules of :class:`ResultsStream`.

    For runs held in memory (the offline loops, a sweep); the same numbers, bit for bit, as
    a :class:`ResultsStream` fed the same rows returns (tested): the squares are summed in
    row order.

    :param columns: one array per column of the run
    :param rms_from: the RMS covers rows with ``time >= rms_from``
    :return: what :meth:`ResultsStream.summary` returns
    """
    time, output = columns['time'], columns['plant_output']
    lost = np.isnan(output)  # lost by the channel, or (after the divergence) not finite
    diverged_at = divergence = None
    row = time.size
    watched = ('plant_output', 'control', *law_columns(tuple(columns)))
    beyond = {name: first_divergence(columns[name],
                                     ignore=lost if name == 'plant_output' else None)
              for name in watched}
    first = {name: row for name, row in beyond.items() if row is not None}
    if first:
        row = min(first.values())
        name = next(name for name in watched if first.get(name) == row)
        diverged_at = float(time[row])
        divergence = f'{name} = {float(columns[name][row])!r} at t = {diverged_at:g} s'

    def finite(values: np.ndarray) -> Optional[float]:
        return float(values[-1]) if values.size and math.isfinite(values[-1]) else None

    return {
        'rms_from': rms_from,
        'rms_tracking_error': _reported(rms_after(time, columns['tracking_error'], rms_from,
                                                  lost)),
        **_finals({name: finite(columns[name]) for name in law_columns(tuple(columns))}),
        'diverged': diverged_at is not None,
        'diverged_at': diverged_at,
        'divergence': divergence,
        'divergence_limit': DIVERGENCE_LIMIT,
        'samples': int(time.size),
        'lost_measurements': int(np.count_nonzero(lost[:row])),  # before the divergence
        'duration': finite(time),
    }


def _finals(values: dict[str, Optional[float]]) -> dict[str, Any]:
    """Return the summary's final parameters: ``final_gain_y``/``_r``, or a self-tuner's."""
    if set(values) == {'gain_y', 'gain_r'}:
        return {'final_gain_y': values['gain_y'], 'final_gain_r': values['gain_r']}
    return {'final_parameters': values}


class ResultsStream:
    """
    Writes a run's rows as they come and keeps what the summary and the figure need.

    The CSV is written to ``path`` + ``.partial`` and renamed at :meth:`finish`, so an
    interrupted run leaves no file that looks like a result; :meth:`discard` removes it, and
    :meth:`keep_partial` keeps it under that name (the rows of a run that was stopped).
    If the file cannot be written (a full disk), :meth:`add` and :meth:`finish` remove it and
    raise :class:`OSError` with its name; the summary then still covers the rows added.

    :param path: the CSV file
    :param rms_from: the RMS covers rows with ``time >= rms_from``
    :param columns: the run's columns (default: the lesson's law's)
    :raises OSError: if the file cannot be created
    """

    def __init__(self, path: Path, rms_from: float, columns: Sequence[str] = COLUMNS) -> None:
        self.columns = tuple(columns)
        self._watched = tuple((name, self.columns.index(name)) for name in (
            'plant_output', 'control', *law_columns(self.columns)))
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self._file = open(self.partial, 'w', newline='', encoding='utf-8')
        self._writer = csv.writer(self._file, lineterminator='\n')
        #: why the file could not be written (then removed), None while it could
        self.error: Optional[OSError] = None
        self._guarded(self._writer.writerow, self.columns)
        self._rms_from = rms_from
        self._squares = 0.0
        self._count = 0
        self.rows = 0
        #: rows whose measurement was lost (NaN plant_output): left out of the RMS
        self.missing = 0
        self.last: Optional[tuple] = None
        self.diverged_at: Optional[float] = None
        self.diverged_because: Optional[str] = None
        self._plot: list[tuple] = []
        self._stride = 1

    def add(self, row: Sequence[float]) -> None:
        """
        Write one row (in the order of :attr:`columns`) and account for it.

        :param row: the row
        :raises OSError: if the CSV cannot be written (it is then removed; see :attr:`error`)
        """
        if self.error is None:
            self._guarded(self._writer.writerow, [_cell(value) for value in row])
        self.rows += 1
        self.last = tuple(row)
        time, error = row[0], row[4]
        lost = math.isnan(row[2])  # a measurement the plant's channel lost (published as NaN)
        if not lost and time >= self._rms_from:
            self._squares += error * error
            self._count += 1
        if self.diverged_at is None:
            for name, column in self._watched:
                value = row[column]
                if name == 'plant_output' and math.isnan(value):
                    continue  # lost, not diverged
                if diverged(value):
                    self.diverged_at = time
                    self.diverged_because = f'{name} = {value!r} at t = {time:g} s'
                    break
        if lost and self.diverged_at is None:
            self.missing += 1  # (from the divergence on, a NaN output is the divergence's)
        if (self.rows - 1) % self._stride == 0:
            self._plot.append(tuple(row))
            if len(self._plot) >= 2 * PLOT_POINTS:
                self._plot = self._plot[::2]
                self._stride *= 2

    @property
    def plot_rows(self) -> int:
        """Return how many rows are kept for the figure (at most twice PLOT_POINTS)."""
        return len(self._plot)

    def rms(self) -> Optional[float]:
        """
        Return the RMS tracking error over ``time >= rms_from``.

        :return: the RMS; None if no row qualifies or it is not finite (a diverged run)
        """
        return _reported(rms_of_squares(self._squares, self._count))

    def plot_columns(self) -> dict[str, np.ndarray]:
        """
        Return the decimated rows for the figure, values beyond the divergence limit masked.

        :return: one array per column
        """
        data = np.array(self._plot, dtype=float).reshape(-1, len(self.columns))
        data[:, 1:][diverged(data[:, 1:])] = np.nan
        return {name: data[:, index] for index, name in enumerate(self.columns)}

    def _guarded(self, write: Callable[..., Any], *args: Any) -> None:
        """Write; if that fails, remove the partial file and raise the error with its name."""
        try:
            write(*args)
        except OSError as error:
            self.discard()
            self.error = OSError(error.errno, error.strerror, str(self.partial))
            raise self.error from None

    def finish(self) -> None:
        """
        Close the CSV and give it its name.

        :raises OSError: if it cannot be written (it is then removed)
        """
        if self.error is not None:
            raise self.error
        self._guarded(self._file.close)
        os.replace(self.partial, self.path)

    def keep_partial(self) -> Path:
        """
        Close the CSV and keep it as ``path`` + ``.partial``: the rows of a run that stopped.

        :return: the partial file
        :raises OSError: if it cannot be written (it is then removed)
        """
        if self.error is not None:
            raise self.error
        self._guarded(self._file.close)
        return self.partial

    def discard(self) -> None:
        """Close and remove the partial CSV (the run did not complete)."""
        try:
            self._file.close()
        except OSError:
            pass  # (a full disk: what the buffer held goes with the file)
        self.partial.unlink(missing_ok=True)

    def summary(self) -> dict[str, Any]:
        """
        Return the numbers a summary is made of (JSON-ready: finite numbers or None).

        :return: RMS, final gains, divergence, rows
        """
        last = self.last or (math.nan,) * len(self.columns)

        def finite(value: float) -> Optional[float]:
            return float(value) if math.isfinite(value) else None

        return {
            'rms_from': self._rms_from,
            'rms_tracking_error': self.rms(),
            **_finals({name: finite(last[self.columns.index(name)])
                       for name in law_columns(self.columns)}),
            'diverged': self.diverged_at is not None,
            'diverged_at': self.diverged_at,
            'divergence': self.diverged_because,
            'divergence_limit': DIVERGENCE_LIMIT,
            'samples': self.rows,
            'lost_measurements': self.missing,
            'duration': finite(last[0]),
        }
