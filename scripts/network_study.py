#!/usr/bin/env python3
"""
How much measurement delay and sample loss the lesson's loop takes: RMS against both.

Runs the lesson's study (40 s at 500 Hz) with ``measurement_delay`` of 0 to 200 ticks and
``measurement_dropout`` of 0 to 50%, with the unmodified law and with sigma-modification,
in the compiled offline loop: the nodes in lockstep compute the same bits (tested for every
plant option, delay and dropout included), 64 runs in seconds instead of minutes. Writes
docs/network_study.png and docs/network_study.md. Run with the virtual environment's python.
"""

import argparse
from dataclasses import replace
from pathlib import Path
import sys

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.offline.compiled_loop import simulate_compiled
from direct_str_ros.offline.sampled_loop import Scenario
from direct_str_ros.tools.results import DIVERGENCE_LIMIT
import numpy as np

REPO = Path(__file__).resolve().parents[1]
DELAYS = [0, 1, 2, 5, 10, 20, 50, 100, 125, 150, 155, 160, 165, 170, 200]
DROPOUTS = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
LAWS = {'unmodified law': AdaptiveLawConfig(),
        'sigma-modification 0.01': AdaptiveLawConfig(leakage='sigma', leakage_gain=0.01)}


def outcome(scenario: Scenario) -> float:
    """Return the RMS tracking error over t >= 25 s, inf if the run diverged."""
    run = simulate_compiled(scenario)
    values = np.concatenate([run[name] for name in ('control', 'gain_y', 'gain_r')])
    measured = run['plant_output'][~np.isnan(run['plant_output'])]
    if not (np.all(np.abs(values) <= DIVERGENCE_LIMIT) and
            np.all(np.abs(measured) <= DIVERGENCE_LIMIT)):
        return np.inf
    error = run['tracking_error'][(run['time'] >= 25.0) & ~np.isnan(run['tracking_error'])]
    return float(np.sqrt(np.mean(error ** 2)))


def main() -> int:
    """Sweep, tabulate, draw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--docs', type=Path, default=REPO / 'docs')
    options = parser.parse_args()
    base = Scenario()
    delay_rms = {name: [outcome(replace(base, law=law, plant=PlantConfig(
        measurement_delay=d))) for d in DELAYS] for name, law in LAWS.items()}
    drop_rms = {name: [outcome(replace(base, law=law, plant=PlantConfig(
        measurement_dropout=p, noise_seed=1))) for p in DROPOUTS] for name, law in LAWS.items()}
    lines = ['# Delay and sample loss (scripts/network_study.py)', '',
             "The lesson's study at 500 Hz (one tick = 2 ms); RMS tracking error for t >= 25 s "
             '(lost samples left out); inf: diverged.', '',
             '| delay, ticks (ms) | ' + ' | '.join(LAWS) + ' |',
             '| --- | ' + ' | '.join('---' for _ in LAWS) + ' |']
    for index, d in enumerate(DELAYS):
        lines.append(f'| {d} ({2 * d} ms) | ' + ' | '.join(
            f'{delay_rms[name][index]:.4g}' for name in LAWS) + ' |')
    lines += ['', '| dropout | ' + ' | '.join(LAWS) + ' |',
              '| --- | ' + ' | '.join('---' for _ in LAWS) + ' |']
    for index, p in enumerate(DROPOUTS):
        lines.append(f'| {100 * p:.0f}% | ' + ' | '.join(
            f'{drop_rms[name][index]:.4g}' for name in LAWS) + ' |')
    text = '\n'.join(lines) + '\n'
    (options.docs / 'network_study.md').write_text(text, encoding='utf-8')
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for name in LAWS:
        axes[0].semilogy([2 * d for d in DELAYS], np.minimum(delay_rms[name], 1e3), 'o-',
                         label=name)
        axes[1].semilogy([100 * p for p in DROPOUTS], np.minimum(drop_rms[name], 1e3), 'o-',
                         label=name)
    axes[0].set_xlabel('measurement delay [ms] (2 ms a tick)')
    axes[1].set_xlabel('measurement dropout [%]')
    for axis in axes:
        axis.set_ylabel('RMS tracking error, t >= 25 s')
        axis.grid(True, which='both')
        axis.legend()
    figure.suptitle("The lesson's loop with a delayed, lossy measurement (1e3: diverged)")
    figure.savefig(options.docs / 'network_study.png', dpi=110)
    plt.close(figure)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
