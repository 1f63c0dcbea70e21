"""
The benchmark's comparison of a result with a stored one, figure by figure.

Every figure a comparison judges, with its runs (:func:`figures`); a figure is worse when
every new run is worse than every stored run (:func:`verdict`), and the exit code of
``benchmark`` is then :data:`WORSE`; the rows (:func:`compare`), their Markdown
(:func:`comparison_markdown`) and the one line said at the end (:func:`verdict_line`).
"""

import math
from pathlib import Path
import statistics
from typing import Any, Optional


#: Exit code when a figure got worse than the compared result beyond the run-to-run spread.
WORSE = 1
#: The wall-clock loop's figures compared, and which way is better.
WALL_FIGURES = {'achieved_rate_hz': 'higher', 'period_error_p99_pct': 'lower',
                'missed_ticks_pct': 'lower', 'latency_p50_us': 'lower',
                'latency_p99_us': 'lower'}
#: A fleet's figures compared, and which way is better.
FLEET_FIGURES = {'missed_ticks_pct': 'lower', 'period_error_p99_pct': 'lower',
                 'latency_p50_us': 'lower', 'latency_p99_us': 'lower'}
#: Per-tick counts are compared at this resolution (their last digits are the run's edges).
COUNT_DIGITS = 2
#: How a result counted missed ticks (its ``missed_ticks_count``): the periods of the grid
#: without a tick, the grid's phase the one with the fewest (``benchmark_wall.
#: skipped_ticks``). A result counted another way has its missed-tick figures named apart
#: (:data:`EARLIER_COUNTS`), so that they are not compared with this count.
MISSED_TICKS_COUNT = 'periods without a tick, the fewest over the grid phase'
#: The earlier counts, by ``missed_ticks_count`` (None: a result without the key), and the
#: suffix that names their missed-tick figures apart.
EARLIER_COUNTS = {
    # until 2026-12-18: the grid a little before where most ticks start
    'periods without a tick': " (missed ticks on the bulk's grid)",
    None: ' (missed ticks counted per gap)',  # until 2026-12-16: each gap of k periods k - 1
}


def phased(row: dict[str, Any]) -> str:
    """
    Return what names a wall row apart whose controller is not a quarter period after the plant.

    The benchmark's phase (``benchmark_wall.offsets``) was a quarter period until
    2026-12-18, and is at least 0.5 ms since (1 kHz: half a period): the latency of such a
    row measures another phase, and is not compared with a quarter period's.

    :param row: a ``wall`` row (its ``rate_hz``, ``trigger``, ``controller_offset_us``)
    :return: ``''``, or ``', controller +500 us'``
    """
    offset = row.get('controller_offset_us')
    quarter = 0.25e6 / row['rate_hz']
    if row.get('trigger', 'timer') != 'timer' or offset is None or \
            math.isclose(offset, quarter, rel_tol=1e-6):
        return ''
    return f', controller +{offset:g} us'


def figures(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """
    Return every figure of a benchmark result that a comparison judges, with its runs.

    Reads this version's results (``run_values``, budgets' ``runs``) and earlier ones, which
    stored most figures as one summary value (a median or a best run) without its runs:
    such a figure is ``summary_only``.

    :param results: a benchmark result, as :func:`main` writes it
    :return: by name: ``runs`` (one value per run), ``better`` (``'lower'`` or
        ``'higher'``), ``summary_only``
    """
    found: dict[str, dict[str, Any]] = {}
    count = results.get('missed_ticks_count')
    counted = '' if count == MISSED_TICKS_COUNT else \
        EARLIER_COUNTS.get(count, f' (missed ticks counted as {count!r})')

    def add(name: str, values: Any, better: str = 'lower', summary_only: bool = False,
            digits: Optional[int] = None) -> None:
        # (a figure a run could not measure, NaN: a loop that never ticked, the bare
        # timers' latency, is left out; one that no run measured is not compared)
        runs = [float(value) for value in values
                if value is not None and math.isfinite(float(value))]
        if digits is not None:
            runs = [round(value, digits) for value in runs]
        if runs:
            found[name] = {'runs': runs, 'better': better, 'summary_only': summary_only}

    def section_figure(section: dict[str, Any], key: str, name: str,
                       better: str = 'lower') -> None:
        values = (section.get('run_values') or {}).get(key)
        if values:
            add(name, values, better)
        elif section.get(key) is not None:
            add(name, [section[key]], better, summary_only=True)

    core = results.get('core') or {}
    for key, label in (('controller_tick_us', 'one controller tick, us'),
                       ('offline_run_s', 'offline loop, s'),
                       ('compiled_run_s', 'compiled loop, s'),
                       ('lesson_run_s', "the lesson's program, s (the machine's speed)")):
        section_figure(core, key, f'core: {label}')
    for row in results.get('lockstep') or []:
        law = '' if row.get('law', 'mrac') == 'mrac' else f", {row['law']}"  # (the study's)
        add(f"lockstep, {row['mode']}, {row['executor']}{law}: wall s",
            row.get('runs') or [row['wall_s']], summary_only=not row.get('runs'))
    commands = results.get('commands') or {}
    for key, label in (('run_scenario_s', 'run_scenario s'),
                       ('lesson_program_s', "the lesson's program s"),
                       ('ratio', 'ratio')):
        section_figure(commands, key, f'commands: {label}')
    for row in results.get('wall') or []:
        where = (f"wall, {row['mode']}, {row['executor']}, {row.get('trigger', 'timer')}, "
                 f"{row['rate_hz']:g} Hz{phased(row)}")
        for key, better in WALL_FIGURES.items():
            section_figure(row, key, f'{where}: {key}' + (counted if 'missed' in key else ''),
                           better)
    fleet = results.get('fleet') or {}
    for row in fleet.get('rows') or []:
        where = (f"fleet, {row['mode']}, {row['executor']}, {row['loops']} loops, "
                 f"{row['rate_hz']:g} Hz")
        for key, better in FLEET_FIGURES.items():
            section_figure(row, key, f'{where}: {key}' + (counted if 'missed' in key else ''),
                           better)
    for best in fleet.get('largest') or []:
        add(f"fleet, {best['mode']}, {best['executor']}, {fleet['rate_hz']:g} Hz: the "
            f"largest N under {fleet['limit_pct']:g}% missed ticks{counted}", best['runs'],
            'higher')
    sweep = results.get('sweep') or {}
    for key in ('command_wall_s', 'runs_wall_s', 'one_run_one_core_ms', 'lesson_program_s',
                'ratio'):
        if key not in sweep:
            continue
        if sweep.get('run_values'):
            section_figure(sweep, key, f'sweep: {key}')
        elif sweep.get(key) is not None:  # measured once
            add(f'sweep: {key}', [sweep[key]])
    hop = results.get('hop') or {}
    for key in ('hop_us', 'publish_us'):
        if hop.get('run_values'):
            section_figure(hop, key, f'hop: {key}')
        elif hop.get(key) is not None:  # measured once
            add(f'hop: {key}', [hop[key]])
    budget = results.get('budget')
    if budget:
        add('budget: the tick, us', budget['tick_us']['runs'])
        add('budget: outside the callbacks, us', budget['outside_us']['runs'])
        for name, node in budget['nodes'].items():
            for part, value in node['parts_us'].items():
                add(f'budget, {name}: {part} us', value['runs'])
            add(f'budget, {name}: sum us', node['total_us']['runs'])
            for key in ('publications', 'deliveries'):
                add(f'budget, {name}: {key} per tick', node[key]['runs'],
                    digits=COUNT_DIGITS)
    return found


def verdict(old: dict[str, Any], new: dict[str, Any]) -> str:
    """
    Judge one figure: ``'worse'``, ``'better'``, ``'within spread'`` or ``'not judged'``.

    Worse means every new run is worse than every stored run (for a figure where lower is
    better: the new minimum above the stored maximum). If nothing changed, the runs of both
    sides are exchangeable, and so complete separation happens by chance with probability
    1 / C(n + m, n) for n and m runs (1 in 20 for 3 and 3, 1 in 252 for 5 and 5): the rule
    needs no assumption on the distribution of the noise. A side with fewer than two runs,
    or only a stored summary, has no spread to judge by.

    :param old: the stored figure (see :func:`figures`)
    :param new: this run's
    :return: the verdict
    """
    if old['summary_only'] or new['summary_only'] or len(old['runs']) < 2 or \
            len(new['runs']) < 2:
        return 'not judged'
    sign = 1.0 if new['better'] == 'lower' else -1.0
    old_runs = [sign * value for value in old['runs']]
    new_runs = [sign * value for value in new['runs']]
    if min(new_runs) > max(old_runs):
        return 'worse'
    if max(new_runs) < min(old_runs):
        return 'better'
    return 'within spread'


def compare(old: dict[str, Any], new: dict[str, Any]) -> list[dict[str, Any]]:
    """
    Compare two benchmark results figure by figure (the figures both have).

    :param old: the stored result
    :param new: this run's
    :return: one row per common figure: ``figure``, ``old`` and ``new`` (see
        :func:`figures`), ``verdict``
    """
    before, after = figures(old), figures(new)
    return [{'figure': name, 'old': before[name], 'new': figure,
             'verdict': verdict(before[name], figure),
             'every_run_worse': every_run_worse(before[name], figure)}
            for name, figure in after.items() if name in before]


def every_run_worse(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """
    Tell whether every new run is worse than every stored value (for an unjudged figure).

    Said of a figure :func:`verdict` does not judge, so that a change is not silent.

    :param old: the stored figure
    :param new: this run's
    :return: True if so
    """
    sign = 1.0 if new['better'] == 'lower' else -1.0
    return min(sign * value for value in new['runs']) > \
        max(sign * value for value in old['runs'])


def _span(figure: dict[str, Any]) -> str:
    runs = figure['runs']
    if figure['summary_only']:
        return f'{runs[0]:.4g} (stored without its runs)'
    return (f'{min(runs):.4g} / {statistics.median(runs):.4g} / {max(runs):.4g} '
            f'({len(runs)})')


def comparison_markdown(rows: list[dict[str, Any]], old: dict[str, Any],
                        new: dict[str, Any], source: Path) -> str:
    """
    Format a comparison as a Markdown section ending with its verdict line.

    :param rows: :func:`compare`'s rows
    :param old: the stored result
    :param new: this run's
    :param source: the stored result's file
    :return: the section
    """
    before, after = (result.get('machine', {}) for result in (old, new))
    lines = [f"## Compared with {source} ({before.get('date', 'undated')})", '',
             'Each side: minimum / median / maximum of its runs (how many). A figure is '
             'worse when every run of this benchmark is worse than every stored run, better '
             'in the opposite case, otherwise within the run-to-run spread; one with a '
             'single value on a side (measured once, or stored without its runs) is shown, '
             'not judged.', '']
    for key in ('cpu', 'cores', 'system', 'python', 'rclpy', 'rmw'):
        if before.get(key) != after.get(key):
            lines += [f'Not the same {key}: stored {before.get(key)!r}, this run '
                      f"{after.get(key)!r}; a difference may be the machine's.", '']
    lines += ['| figure | stored | this run | median change | verdict |',
              '| --- | --- | --- | --- | --- |']
    for row in rows:
        old_median = statistics.median(row['old']['runs'])
        new_median = statistics.median(row['new']['runs'])
        change = f'{100 * (new_median - old_median) / abs(old_median):+.1f}%' \
            if old_median else 'n/a'
        verdict_text = row['verdict'] if row['verdict'] != 'worse' else '**worse**'
        if row['verdict'] == 'not judged' and row['every_run_worse']:
            verdict_text += ' (every run worse than the stored value)'
        lines.append(f"| {row['figure']} | {_span(row['old'])} | {_span(row['new'])} | "
                     f'{change} | {verdict_text} |')
    lines.append('')
    unmeasured = len(set(figures(old)) - set(figures(new)))
    if unmeasured:
        lines += [f'{unmeasured} stored figures were not measured in this run.', '']
    lines.append(verdict_line(rows))
    return '\n'.join(lines) + '\n'


def verdict_line(rows: list[dict[str, Any]]) -> str:
    """
    Say in one line whether a figure got worse beyond its run-to-run spread.

    :param rows: :func:`compare`'s rows
    :return: the line (it begins with ``WORSE:`` when one did); it also names the figures
        not judged whose every run is worse than the stored value
    """
    worse = [row['figure'] for row in rows if row['verdict'] == 'worse']
    judged = sum(row['verdict'] != 'not judged' for row in rows)
    unjudged = [row['figure'] for row in rows
                if row['verdict'] == 'not judged' and row['every_run_worse']]
    also = ('; not judged (no spread on a side), but every run worse than the stored value: '
            + '; '.join(unjudged)) if unjudged else ''
    if worse:
        return (f'WORSE: {len(worse)} of {judged} judged figures got worse beyond their '
                f"run-to-run spread: {'; '.join(worse)}{also}")
    return (f'No figure got worse beyond its run-to-run spread ({judged} judged, '
            f'{len(rows) - judged} not judged){also}.')
