"""
Results of a run: the four-panel figure, beside the CSV table and the summary numbers.

The CSV and the summary have their home in :mod:`~direct_str_ros.offline.results_file`
(without rclpy: the lockstep clock node writes its results file with it); their names are
imported here for the tools, scripts and tests that take them from this module. A diverged
run's figure marks the divergence and leaves out the values beyond
:data:`~direct_str_ros.core.divergence.DIVERGENCE_LIMIT`.
"""

from pathlib import Path
from typing import Optional

from direct_str_ros.core.divergence import DIVERGENCE_LIMIT
from direct_str_ros.offline.results_file import (
    law_columns, PLOT_POINTS, read_csv, ResultsStream, ROW_TOPICS, RowAssembler,
    summarize_columns, write_csv)
import numpy as np

#: What this module offers: :func:`plot`, and the names of the results file's home.
__all__ = ['DIVERGENCE_LIMIT', 'plot', 'PLOT_POINTS', 'read_csv', 'ResultsStream', 'ROW_TOPICS',
           'RowAssembler', 'summarize_columns', 'write_csv']


def plot(path: Path, columns: dict[str, np.ndarray], title: str,
         diverged_at: Optional[float] = None) -> None:
    """
    Draw the four panels (outputs, error, the law's parameters, control) into a PNG.

    :param path: the PNG file to write
    :param columns: the run's columns (non-finite values leave gaps)
    :param title: the figure title
    :param diverged_at: the time the run diverged, marked on every panel (None: it did not)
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
    if 'gain_y' in columns:
        axes[1, 0].plot(t, columns['gain_y'], label='gain_y (k_y)')
        axes[1, 0].plot(t, columns['gain_r'], label='gain_r (k_r)')
        axes[1, 0].set_ylabel('controller gains')
    else:  # the self-tuner: its estimate, and t0
        for name in law_columns(tuple(columns)):
            axes[1, 0].plot(t, columns[name], ':' if name == 't0' else '-', label=name)
        axes[1, 0].set_ylabel('estimated controller parameters')
    axes[1, 1].plot(t, columns['control'])
    axes[1, 1].set_ylabel('control input u')
    for axis in axes.flat:
        axis.grid(True)
        axis.set_xlabel('time [s]')
        if diverged_at is not None:
            axis.axvline(diverged_at, color='red', linestyle='--', linewidth=1)
    axes[0, 0].legend()
    axes[1, 0].legend()
    if diverged_at is not None:
        title += (f'\nDIVERGED at t = {diverged_at:g} s (values beyond {DIVERGENCE_LIMIT:g} '
                  'not drawn)')
    figure.suptitle(title)
    figure.savefig(path, dpi=110, format='png')
    plt.close(figure)
