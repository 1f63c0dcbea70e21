#!/usr/bin/env python3
"""
Run the robustness study on the nodes and draw it: the unmodified law and each modification.

Runs ``run_scenario`` (in lockstep, on the real nodes) for config/robustness_study.yaml
alone and with each file of config/robustness/ on top, into results/robustness/<variant>/,
then draws docs/robustness_study.png (the plant output and k_y of every variant) and writes
the outcome table docs/robustness_study.md. Run it with the virtual environment's python
(scripts/bootstrap.sh makes it): ``.venv/bin/python scripts/robustness_study.py``.
"""

import argparse
import json
from pathlib import Path
import sys

from direct_str_ros.core.divergence import diverged
from direct_str_ros.tools.results import read_csv
from direct_str_ros.tools.scenario import main as run_scenario
import numpy as np

REPO = Path(__file__).resolve().parents[1]
BASE = REPO / 'config' / 'robustness_study.yaml'
VARIANTS = {
    'unmodified': None,
    'sigma': 'sigma-modification, leakage_gain 0.1',
    'e_modification': 'e-modification, leakage_gain 0.5',
    'projection': 'projection onto k_y in [-3, 0], k_r in [0, 3]',
    'dead_zone': 'dead zone 0.3',
    'normalization': 'normalization 1.0',
}


def run(output: Path) -> dict[str, dict]:
    """Run every variant; return each one's summary."""
    summaries = {}
    for name in VARIANTS:
        files = ['--params-file', str(BASE)]
        if name != 'unmodified':
            files += ['--params-file', str(REPO / 'config' / 'robustness' / f'{name}.yaml')]
        directory = output / name
        print(f'[robustness_study] {name}', file=sys.stderr, flush=True)
        code = run_scenario([*files, '--output-dir', str(directory), '--quiet',
                             '--rms-from', '30'])
        if code != 0:
            raise SystemExit(f'run_scenario failed for {name} with exit code {code}')
        summaries[name] = json.loads((directory / 'summary.json').read_text())
    return summaries


def table(output: Path, summaries: dict[str, dict]) -> str:
    """Return the outcome as a Markdown table."""
    lines = ['| law | bounded over the run | diverged at | RMS error, t >= 30 s | k_y range '
             '| k_r range |',
             '| --- | --- | --- | --- | --- | --- |']
    for name, summary in summaries.items():
        columns = read_csv(output / name / 'results.csv')
        finite = {key: values[~diverged(values)]
                  for key, values in columns.items()}
        rms = summary['rms_tracking_error']
        label = 'unmodified law' if VARIANTS[name] is None else VARIANTS[name]
        diverged = summary['diverged_at']
        ranges = [f'[{finite[k].min():.3g}, {finite[k].max():.3g}]'
                  + (' until it diverged' if diverged is not None else '')
                  for k in ('gain_y', 'gain_r')]
        lines.append(f"| {label} | {'no' if summary['diverged'] else 'yes'} | "
                     f"{'-' if diverged is None else f'{diverged:.1f} s'} | "
                     f"{'-' if rms is None or diverged is not None else f'{rms:.3f}'} | "
                     f'{ranges[0]} | {ranges[1]} |')
    return '\n'.join(lines) + '\n'


def figure(output: Path, path: Path) -> None:
    """Draw the plant output and k_y of every variant."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    for name in VARIANTS:
        columns = read_csv(output / name / 'results.csv')
        with np.errstate(invalid='ignore'):
            shown = {k: np.where(np.abs(v) <= 10.0, v, np.nan) for k, v in columns.items()}
        label = 'unmodified law' if VARIANTS[name] is None else VARIANTS[name]
        axes[0].plot(columns['time'], shown['plant_output'], label=label, linewidth=0.8)
        axes[1].plot(columns['time'], shown['gain_y'], label=label, linewidth=1.0)
    axes[0].set_ylabel('plant output y (|y| <= 10 drawn)')
    axes[1].set_ylabel('feedback gain k_y (|k_y| <= 10 drawn)')
    axes[1].set_xlabel('time [s]')
    for axis in axes:
        axis.grid(True)
    axes[1].legend(fontsize=8, loc='lower left')
    fig.suptitle('Rohrs et al. (1985): unmodelled actuator 229/(s^2+30s+229), '
                 'r = 0.3 + 1.85 sin(16.1 t), on the nodes in lockstep at 500 Hz')
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    """Run, tabulate, draw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--output-dir', type=Path, default=REPO / 'results' / 'robustness')
    parser.add_argument('--docs', type=Path, default=REPO / 'docs')
    parser.add_argument('--reuse', action='store_true',
                        help='draw and tabulate the results already in --output-dir')
    options = parser.parse_args()
    if options.reuse:
        summaries = {name: json.loads((options.output_dir / name / 'summary.json').read_text())
                     for name in VARIANTS}
    else:
        summaries = run(options.output_dir)
    text = table(options.output_dir, summaries)
    (options.docs / 'robustness_study.md').write_text(
        '# Robustness study (scripts/robustness_study.py)\n\n' + text, encoding='utf-8')
    figure(options.output_dir, options.docs / 'robustness_study.png')
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
