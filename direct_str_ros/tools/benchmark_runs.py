"""
The benchmark's helpers shared by its sections: progress, and what repeated runs give.

Progress on stderr (:func:`log`), the spread of repeated runs (:func:`spread`) and its cell in
a report's table (:func:`spread_cell`), and the medians and values of several runs' results
(:func:`median_of`, :func:`values_of`).
"""

import statistics
import sys
from typing import Any


def log(message: str) -> None:
    """
    Report progress on stderr.

    :param message: the text
    """
    print(f'[benchmark] {message}', file=sys.stderr, flush=True)


def spread(values: list[float]) -> dict[str, Any]:
    """
    Return the minimum, median and maximum of repeated runs, and the runs.

    :param values: one value per run
    :return: ``{'min', 'median', 'max', 'runs'}``
    """
    return {'min': min(values), 'median': statistics.median(values), 'max': max(values),
            'runs': list(values)}


def median_of(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """
    Return the median of each measurement over several runs (per key, also inside dicts).

    :param runs: the runs' results, with the same keys
    :return: the medians
    """
    first = runs[0]
    return {key: median_of([run[key] for run in runs]) if isinstance(first[key], dict)
            else statistics.median(float(run[key]) for run in runs) for key in first}


def values_of(runs: list[dict[str, Any]]) -> dict[str, list[float]]:
    """
    Return every run's value of each plain measurement (those not inside dicts).

    :param runs: the runs' results, with the same keys
    :return: the values by key, one per run
    """
    return {key: [float(run[key]) for run in runs] for key in runs[0]
            if not isinstance(runs[0][key], dict)}


def spread_cell(figure: dict[str, Any], digits: int = 1) -> str:
    """Return a spread as ``median (min-max)``."""
    return (f"{figure['median']:.{digits}f} ({figure['min']:.{digits}f}-"
            f"{figure['max']:.{digits}f})")
