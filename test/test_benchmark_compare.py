"""
The benchmark's comparison with a stored result, on synthetic results and on the stored one.

The rule is restated here from its definition (a figure is worse when every new run is worse
than every stored run), not taken from the code's output.
"""

import copy
import json
from pathlib import Path
import statistics

from direct_str_ros.nodes.tick_log import PARTS
from direct_str_ros.tools.benchmark import main
from direct_str_ros.tools.benchmark_compare import (
    compare, figures, MISSED_TICKS_COUNT, verdict_line, WORSE)
from helpers import tmpfs
import pytest

STORED = Path(__file__).resolve().parents[1] / 'docs' / 'benchmark.json'
MACHINE = {'date': '2026-12-16 09:00 UTC', 'cpu': 'a CPU', 'cores': 2, 'system': 'Linux',
           'python': '3.11.7', 'rclpy': '7.1.6', 'rmw': 'rmw_fastrtps_cpp (default)'}


def result(offline_runs, rate_runs, budget_tick_runs):
    """Return a benchmark result with a core, a wall-clock row and a budget."""
    def spread(values):
        return {'min': min(values), 'median': statistics.median(values),
                'max': max(values), 'runs': values}
    template = json.loads(STORED.read_text())  # every key a report prints
    core = {key: value for key, value in template['core'].items() if key != 'run_values'}
    wall = {key: value for key, value in template['wall'][0].items() if key != 'run_values'}
    return {
        'machine': dict(MACHINE), 'repeat': len(offline_runs),
        'core': {**core, 'offline_run_s': statistics.median(offline_runs),
                 'run_values': {'offline_run_s': offline_runs}},
        'wall': [{**wall, 'mode': 'one process', 'executor': 'events', 'trigger': 'timer',
                  'rate_hz': 500.0, 'controller_offset_us': 500.0,
                  'achieved_rate_hz': statistics.median(rate_runs),
                  'run_values': {'achieved_rate_hz': rate_runs}}],
        'budget': {'ticks': 99, 'runs': len(budget_tick_runs), 'duration_s': 2.0,
                   'rate_hz': 50.0, 'executor': 'events',
                   'tick_us': spread(budget_tick_runs),
                   'accounted_us': spread([0.5 * t for t in budget_tick_runs]),
                   'outside_us': spread([0.5 * t for t in budget_tick_runs]),
                   'nodes': {'plant': {
                       'parts_us': {part: spread([30.0, 31.0, 32.0]) for part in PARTS},
                       'total_us': spread([100.0, 101.0, 103.0]),
                       'publications': spread([1.0, 1.0, 1.0]),
                       'deliveries': spread([2.0, 2.0, 2.0]),
                       'repeated_deliveries': spread([0, 0, 0])}},
                   'topology': {}},
    }


OLD = result([0.20, 0.22, 0.25], [499.0, 499.5, 500.0], [800.0, 850.0, 900.0])


def write(path, data):
    path.write_text(json.dumps(data))
    return str(path)


def expected_verdict(old_runs, new_runs, better='lower'):
    sign = 1 if better == 'lower' else -1
    old_runs, new_runs = [sign * v for v in old_runs], [sign * v for v in new_runs]
    if min(new_runs) > max(old_runs):
        return 'worse'
    if max(new_runs) < min(old_runs):
        return 'better'
    return 'within spread'


def test_a_result_within_the_spread_passes(tmp_path, capsys):
    new = result([0.21, 0.24, 0.30], [499.2, 499.9, 500.1], [820.0, 880.0, 950.0])
    report = tmp_path / 'report.md'
    assert main(['--load', write(tmp_path / 'new.json', new), '--compare',
                 write(tmp_path / 'old.json', OLD), '--markdown', str(report)]) == 0
    text = report.read_text()
    assert 'No figure got worse beyond its run-to-run spread' in text
    # the stored and new minimum / median / maximum, never the median alone
    row = next(line for line in text.splitlines() if line.startswith('| core: offline'))
    assert '| 0.2 / 0.22 / 0.25 (3) | 0.21 / 0.24 / 0.3 (3) |' in row
    assert row.endswith('| within spread |')
    assert 'No figure got worse' in capsys.readouterr().err
    assert not (tmp_path / 'benchmark.json').exists()  # --load measures and writes nothing


def test_a_worse_result_is_named_and_fails(tmp_path, capsys):
    # the offline loop: every new run slower than every stored run; the rate (higher is
    # better) lower in every run; the budget's tick overlaps the stored runs
    new = result([0.26, 0.27, 0.31], [497.0, 498.0, 498.9], [880.0, 905.0, 990.0])
    report = tmp_path / 'report.md'
    assert main(['--load', write(tmp_path / 'new.json', new), '--compare',
                 write(tmp_path / 'old.json', OLD), '--markdown', str(report)]) == WORSE
    text = report.read_text()
    verdicts = {row['figure']: row['verdict'] for row in compare(OLD, new)}
    assert verdicts['core: offline loop, s'] == expected_verdict(
        [0.20, 0.22, 0.25], [0.26, 0.27, 0.31]) == 'worse'
    rate = 'wall, one process, events, timer, 500 Hz: achieved_rate_hz'
    assert verdicts[rate] == expected_verdict(
        [499.0, 499.5, 500.0], [497.0, 498.0, 498.9], 'higher') == 'worse'
    assert verdicts['budget: the tick, us'] == 'within spread'
    line = text.strip().splitlines()[-1]
    assert line.startswith('WORSE: 2 of ')
    assert 'core: offline loop, s' in line and rate in line
    assert 'WORSE: 2 of ' in capsys.readouterr().err
    row = next(line for line in text.splitlines() if line.startswith('| core: offline'))
    assert '| +22.7% | **worse** |' in row  # the medians 0.22 -> 0.27


def test_a_better_result_is_better_and_counts_are_figures():
    new = copy.deepcopy(OLD)
    new['core']['run_values']['offline_run_s'] = [0.10, 0.11, 0.12]
    new['budget']['nodes']['plant']['deliveries']['runs'] = [3.0, 3.0, 3.0]
    verdicts = {row['figure']: row['verdict'] for row in compare(OLD, new)}
    assert verdicts['core: offline loop, s'] == 'better'
    assert verdicts['budget, plant: deliveries per tick'] == 'worse'  # one more per tick
    assert verdicts['budget, plant: update us'] == 'within spread'


def test_one_run_or_a_summary_is_shown_not_judged():
    new = copy.deepcopy(OLD)
    new['core']['run_values']['offline_run_s'] = [9.0]  # one run, far slower
    old = copy.deepcopy(OLD)
    old['wall'][0].pop('run_values')  # a stored median without its runs
    new['wall'][0]['run_values']['achieved_rate_hz'] = [100.0, 101.0]
    rows = compare(old, new)
    verdicts = {row['figure']: row['verdict'] for row in rows}
    rate = 'wall, one process, events, timer, 500 Hz: achieved_rate_hz'
    assert verdicts['core: offline loop, s'] == 'not judged'
    assert verdicts[rate] == 'not judged'
    # not judged, but not silent: every run below the stored 499.5 Hz, and 9 s > 0.25 s
    line = verdict_line(rows)
    assert line.startswith('No figure got worse beyond its run-to-run spread')
    assert line.endswith('but every run worse than the stored value: core: offline loop, s; '
                         f'{rate}.')


def test_the_stored_result_compares_by_what_it_holds(tmp_path):
    stored = json.loads(STORED.read_text())
    found = figures(stored)
    # what the stored result holds: the lockstep rows with their runs, the rest as summaries
    for row in stored['lockstep']:  # (a law other than the lesson's is named: its own row)
        law = f", {row['law']}" if row.get('law', 'mrac') != 'mrac' else ''
        figure = found[f"lockstep, {row['mode']}, {row['executor']}{law}: wall s"]
        assert figure['runs'] == (row.get('runs') or [row['wall_s']])
    assert all(figure['summary_only'] for name, figure in found.items()
               if name.startswith('core: ') and 'run_values' not in stored['core'])
    verdicts = {row['verdict'] for row in compare(stored, stored)}
    assert verdicts <= {'within spread', 'not judged'}
    slower = copy.deepcopy(stored)
    row = slower['lockstep'][0]
    row['runs'] = [max(row['runs']) * 1.1 + index for index in range(3)]
    name = f"lockstep, {row['mode']}, {row['executor']}: wall s"
    verdicts = {r['figure']: r['verdict'] for r in compare(stored, slower)}
    assert verdicts[name] == expected_verdict(stored['lockstep'][0]['runs'], row['runs'])
    assert main(['--load', write(tmp_path / 'new.json', slower), '--compare',
                 str(STORED)]) == (WORSE if verdicts[name] == 'worse' else 0)


def test_missed_ticks_counted_another_way_are_not_compared():
    def with_missed(runs, counted):
        data = copy.deepcopy(OLD)
        data['wall'][0]['run_values']['missed_ticks_pct'] = runs
        if counted:
            data['missed_ticks_count'] = MISSED_TICKS_COUNT
        return data

    name = 'wall, one process, events, timer, 500 Hz: missed_ticks_pct'
    now = with_missed([0.5, 0.6, 0.7], counted=True)
    rows = {row['figure']: row['verdict'] for row in compare(
        with_missed([0.1, 0.2, 0.3], counted=True), now)}
    assert rows[name] == 'worse'  # the same count: judged
    rows = {row['figure'] for row in compare(with_missed([0.1, 0.2, 0.3], counted=False), now)}
    assert name not in rows  # counted per gap (no key): another figure
    assert 'wall, one process, events, timer, 500 Hz: achieved_rate_hz' in rows
    assert name + ' (missed ticks counted per gap)' in figures(with_missed([0.1], False))
    bulk = with_missed([0.1, 0.2, 0.3], counted=True)
    bulk['missed_ticks_count'] = 'periods without a tick'  # (until 2026-12-18)
    assert name + " (missed ticks on the bulk's grid)" in figures(bulk)
    assert name not in {row['figure'] for row in compare(bulk, now)}


def test_a_wall_row_at_another_controller_phase_is_another_figure():
    later = copy.deepcopy(OLD)
    later['wall'][0]['controller_offset_us'] = 1000.0  # half a period at 500 Hz
    name = 'wall, one process, events, timer, 500 Hz: latency_p50_us'
    assert name in figures(OLD)
    assert 'wall, one process, events, timer, 500 Hz, controller +1000 us: latency_p50_us' \
        in figures(later)
    assert name not in {row['figure'] for row in compare(OLD, later)}
    triggered = copy.deepcopy(later)
    triggered['wall'][0]['trigger'] = 'input'  # (no phase: it ticks on the plant's samples)
    assert 'wall, one process, events, input, 500 Hz: latency_p50_us' in figures(triggered)


def test_the_default_is_docs_benchmark_json_when_it_exists(tmp_path, monkeypatch, capsys):
    new = result([0.30, 0.31, 0.32], [499.0, 499.5, 500.0], [800.0, 850.0, 900.0])
    path = write(tmp_path / 'new.json', new)
    monkeypatch.chdir(tmp_path)
    assert main(['--load', path]) == 0  # no docs/benchmark.json here: nothing compared
    assert 'Compared with' not in capsys.readouterr().out
    (tmp_path / 'docs').mkdir()
    write(tmp_path / 'docs' / 'benchmark.json', OLD)
    assert main(['--load', path]) == WORSE
    assert '## Compared with docs/benchmark.json (2026-12-16 09:00 UTC)' in \
        capsys.readouterr().out
    assert main(['--load', path, '--no-compare']) == 0


@pytest.mark.parametrize('content, message', [
    (None, 'cannot be read'), ('{"core": ', 'not JSON'), ('[1]', 'not a benchmark result')])
def test_a_bad_stored_result_is_refused_before_measuring(tmp_path, capsys, content, message):
    path = tmp_path / 'old.json'
    if content is not None:
        path.write_text(content)
    with pytest.raises(SystemExit) as caught:
        main(['--sections', 'core', '--compare', str(path)])
    assert caught.value.code == 2
    assert f'{path}: {message}' in capsys.readouterr().err


def test_the_report_keeps_the_guide_above_the_marker(tmp_path):
    from direct_str_ros.tools.benchmark import REPORT_MARKER
    new = result([0.21, 0.24, 0.30], [499.2, 499.9, 500.1], [820.0, 880.0, 950.0])
    path = write(tmp_path / 'new.json', new)
    page = tmp_path / 'benchmark.md'
    page.write_text(f'# Guide\n\nhow to read it\n\n{REPORT_MARKER}\n\nthe old report\n')
    assert main(['--load', path, '--no-compare', '--markdown', str(page)]) == 0
    text = page.read_text()
    assert text.startswith(f'# Guide\n\nhow to read it\n\n{REPORT_MARKER}\n\n# direct_str_ros')
    assert 'the old report' not in text and '## Where a lockstep tick goes' in text
    plain = tmp_path / 'plain.md'
    plain.write_text('anything\n')
    assert main(['--load', path, '--no-compare', '--markdown', str(plain)]) == 0
    assert plain.read_text().startswith('# direct_str_ros benchmark')


def test_the_stored_page_has_the_marker():
    from direct_str_ros.tools.benchmark import REPORT_MARKER
    assert REPORT_MARKER in (STORED.parent / 'benchmark.md').read_text()


def test_the_sweep_and_the_hop_are_judged_by_their_runs():
    old, new = copy.deepcopy(OLD), copy.deepcopy(OLD)
    old['sweep'] = {'runs': 10000, 'jobs': 2, 'command_wall_s': 16.0,
                    'run_values': {'command_wall_s': [15.5, 16.0, 16.4]}}
    new['sweep'] = {**old['sweep'], 'run_values': {'command_wall_s': [16.5, 17.0, 17.1]}}
    old['hop'] = {'hops': 20000, 'hop_us': 15.0, 'run_values': {'hop_us': [14.0, 15.0, 16.0]}}
    new['hop'] = {**old['hop'], 'run_values': {'hop_us': [15.5, 15.9, 16.2]}}
    verdicts = {row['figure']: row['verdict'] for row in compare(old, new)}
    assert verdicts['sweep: command_wall_s'] == 'worse'
    assert verdicts['hop: hop_us'] == 'within spread'
    # the stored result's runs when it kept them, its one value when it did not
    stored = json.loads(STORED.read_text())
    sweep = stored['sweep']
    assert figures(stored)['sweep: command_wall_s']['runs'] == sweep['run_values'][
        'command_wall_s']
    del sweep['run_values']
    assert figures(stored)['sweep: command_wall_s']['runs'] == [sweep['command_wall_s']]


def test_the_self_tuner_s_lockstep_row_is_a_figure_of_its_own():
    study = {'mode': 'one process', 'executor': 'events', 'wall_s': 6.0,
             'runs': [5.9, 6.0, 6.1]}
    tuner = {**study, 'law': 'direct_str', 'wall_s': 9.0, 'runs': [8.9, 9.0, 9.1]}
    old, new = copy.deepcopy(OLD), copy.deepcopy(OLD)
    old['lockstep'] = [study]  # stored before the self-tuner had a row
    new['lockstep'] = [study, {**tuner, 'runs': [9.5, 9.6, 9.7]}]
    verdicts = {row['figure']: row['verdict'] for row in compare(old, new)}
    # its 9 s are not the study's 6 s got worse: a new figure, with nothing to compare
    assert verdicts['lockstep, one process, events: wall s'] == 'within spread'
    assert 'lockstep, one process, events, direct_str: wall s' not in verdicts
    old['lockstep'] = [study, tuner]
    verdicts = {row['figure']: row['verdict'] for row in compare(old, new)}
    assert verdicts['lockstep, one process, events, direct_str: wall s'] == expected_verdict(
        tuner['runs'], [9.5, 9.6, 9.7])  # worse: every new run above every stored one


@pytest.mark.parametrize('content, message', [
    ({'machine': {}}, "not a whole benchmark result (\"machine\" without ['date'"),
    ({'machine': OLD['machine']}, 'not a whole benchmark result (no whole "repeat")'),
    ({**OLD, 'lockstep': [{'mode': 'one process'}]}, 'not a whole benchmark result (KeyError'),
])
def test_a_result_that_is_not_whole_is_refused_by_name(tmp_path, capsys, content, message):
    # (a KeyError traceback before)
    path = write(tmp_path / 'partial.json', content)
    with pytest.raises(SystemExit) as caught:
        main(['--load', path, '--no-compare'])
    assert caught.value.code == 2
    assert f'{path}: {message}' in capsys.readouterr().err


def test_a_device_is_not_an_output(tmp_path, capsys):
    # the atomic rename would put a regular file in its place
    path = write(tmp_path / 'new.json', OLD)
    with pytest.raises(SystemExit) as caught:
        main(['--load', path, '--no-compare', '--output', '/dev/null'])
    assert caught.value.code == 2
    assert '--output /dev/null: not a regular file' in capsys.readouterr().err
    assert Path('/dev/null').is_char_device()


def test_a_full_disk_loses_neither_the_report_nor_the_other_file(tmp_path, capsys):
    from direct_str_ros.tools.benchmark import WRITE_FAILED
    path = write(tmp_path / 'new.json', OLD)
    with tmpfs(tmp_path / 'small', 'size=4k') as small:
        (small / 'filler').write_bytes(b'x' * 4096)  # the disk is full from here
        stored = small / 'benchmark.json'
        code = main(['--load', path, '--no-compare', '--output', str(stored),
                     '--markdown', str(tmp_path / 'benchmark.md')])
        assert code == WRITE_FAILED
        assert not stored.exists() and list(small.iterdir()) == [small / 'filler']
    out, err = capsys.readouterr()
    assert f'cannot write {stored}: No space left on device' in err
    assert out.startswith('# direct_str_ros benchmark')  # printed all the same
    assert (tmp_path / 'benchmark.md').read_text().startswith('# direct_str_ros benchmark')
