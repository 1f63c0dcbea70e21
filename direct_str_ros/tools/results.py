"""Results of a run: the CSV table, the four-panel figure and the summary numbers."""

import csv
from pathlib import Path

from direct_str_ros.offline.sampled_loop import COLUMNS
import numpy as np


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """
    Write the run's columns as CSV, every value with full double precision.

    :param path: the file to write
    :param columns: one array per name in :data:`~direct_str_ros.offline.sampled_loop.COLUMNS`
    """
    with open(path, 'w', newline='', encoding='utf-8') as file:
        writer = csv.writer(file, lineterminator='\n')
        writer.writerow(COLUMNS)
        for row in zip(*(columns[name] for name in COLUMNS)):
            writer.writerow([repr(float(value)) for value in row])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """
    Read a CSV written by :func:`write_csv`.

    :param path: the file
    :return: one array per column
    """
    with open(path, newline='', encoding='utf-8') as file:
        rows = list(csv.reader(file))
    header, body = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {name: body[:, index] for index, name in enumerate(header)}


def plot(path: Path, columns: dict[str, np.ndarray], title: str) -> None:
    """
    Draw the lesson's four panels (outputs, error, gains, control) into a PNG.

    :param path: the PNG file to write
    :param columns: the run's columns
    :param title: the figure title
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = columns['time']
    figure, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    axes[0, 0].plot(t, columns['plant_output'], label='plant output y')
    axes[0, 0].plot(t, columns['model_output'], '--', label='reference model y_m')
    axes[0, 0].plot(t, columns['reference'], ':', color='grey', label='reference r')
    axes[0, 0].set_ylabel('output')
    axes[0, 1].plot(t, columns['tracking_error'])
    axes[0, 1].set_ylabel('tracking error e = y - y_m')
    axes[1, 0].plot(t, columns['gain_y'], label='gain_y (k_y)')
    axes[1, 0].plot(t, columns['gain_r'], label='gain_r (k_r)')
    axes[1, 0].set_ylabel('controller gains')
    axes[1, 1].plot(t, columns['control'])
    axes[1, 1].set_ylabel('control input u')
    for axis in axes.flat:
        axis.grid(True)
        axis.set_xlabel('time [s]')
    axes[0, 0].legend()
    axes[1, 0].legend()
    figure.suptitle(title)
    figure.savefig(path, dpi=110)
    plt.close(figure)
