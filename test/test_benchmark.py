"""The benchmark's measurements on synthetic timing logs, its lesson loader and its CLI."""

import json
import math
from pathlib import Path
import sys

from direct_str_ros.tools.benchmark import bench_sweep, main, markdown, str_configuration
from direct_str_ros.tools.benchmark_runs import median_of
from direct_str_ros.tools.benchmark_wall import loop_metrics, skipped_ticks
import numpy as np
import pytest

# The comparison with the lesson's own program lives in the repository, not the package.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'benchmarks'))
import lesson_program  # noqa: E402, I100, I202

MS = 1_000_000


def log_of(started, published, output, used=None, inputs=()):
    used = np.full((len(started), len(inputs)), np.nan) if used is None else \
        np.array(used, dtype=float).reshape(len(started), len(inputs))  # as TickLog saves it
    return {'started_ns': np.array(started, dtype=np.int64),
            'published_ns': np.array(published, dtype=np.int64),
            'output': np.array(output, dtype=float), 'used': used,
            'inputs': np.array(inputs)}


def test_loop_metrics_from_known_timings():
    # 1 kHz. The plant publishes y = k at k ms + 50 us. The controller ticks at k ms + 300 us,
    # except that its tick of 3 ms is missed, and it is 100 us late at 5 ms; it has published
    # 20 us after starting, using the plant's latest y.
    plant = log_of([k * MS for k in range(8)], [k * MS + 50_000 for k in range(8)],
                   list(range(8)))
    ticks = [k * MS + 300_000 for k in (0, 1, 2, 4)] + [5 * MS + 400_000] + \
        [k * MS + 300_000 for k in (6, 7)]
    controller = log_of(ticks, [t + 20_000 for t in ticks], [0.0] * 7,
                        used=[[0.0, t // MS, 0.0] for t in ticks],
                        inputs=('reference', 'plant_output', 'model_output'))
    other = log_of([k * MS for k in range(8)], [k * MS for k in range(8)], [0.0] * 8)
    logs = {'plant': plant, 'controller': controller, 'reference_generator': other,
            'reference_model': other}
    metrics = loop_metrics(logs, (0, 8 * MS), 1000.0)
    assert metrics['missed_ticks_pct'] == pytest.approx(100 / 8)
    assert metrics['worst_node_missed_ticks_pct'] == pytest.approx(100 / 8)
    assert metrics['achieved_rate_hz'] == pytest.approx(6 / 0.007)
    assert metrics['period_error_max_pct'] == pytest.approx(100.0)  # the 2 ms gap
    assert metrics['latency_samples'] == 7
    assert metrics['latency_p50_us'] == pytest.approx(270.0)  # 300 + 20 - 50
    assert metrics['latency_p99_us'] == pytest.approx(np.percentile([270.0] * 6 + [370.0], 99))


@pytest.mark.parametrize('controller_ticks', [(), (3,)], ids=['none', 'one'])
def test_a_controller_that_ticked_fewer_than_twice_missed_the_rest_of_the_window(
        controller_ticks):
    # 1 kHz for 10 ms; the other nodes tick every period, the controller (stalled) not at all
    # or once, at 3 ms + 300 us: the wall section's loop and a fleet's starved loop alike.
    inputs = ('reference', 'plant_output', 'model_output')
    every = [k * MS for k in range(10)]
    plant = log_of(every, [t + 50_000 for t in every], list(range(10)))
    ticks = [k * MS + 300_000 for k in controller_ticks]
    controller = log_of(ticks, [t + 20_000 for t in ticks], [0.0] * len(ticks),
                        used=[[0.0, k, 0.0] for k in controller_ticks], inputs=inputs)
    other = log_of(every, every, [0.0] * 10)
    metrics = loop_metrics({'plant': plant, 'controller': controller,
                            'reference_generator': other, 'reference_model': other},
                           (0, 10 * MS), 1000.0)
    assert metrics['ticks'] == len(ticks)
    assert metrics['missed_ticks'] == 10 - len(ticks)
    assert metrics['missed_ticks_pct'] == pytest.approx(100 * (10 - len(ticks)) / 10)
    assert metrics['worst_node_missed_ticks_pct'] == metrics['missed_ticks_pct']
    assert metrics['achieved_rate_hz'] == 0.0
    assert all(math.isnan(metrics[key]) for key in
               ('period_error_p50_pct', 'period_error_p99_pct', 'period_error_max_pct'))
    assert metrics['latency_samples'] == len(ticks)  # the one tick's latency, if any
    if ticks:
        assert metrics['latency_p50_us'] == pytest.approx(270.0)  # 300 + 20 - 50
    else:
        assert math.isnan(metrics['latency_p50_us'])


@pytest.mark.parametrize('late_periods, stall_periods, missed', [
    (0.7, 0.0, 0),  # late by 0.7 of a period: the next tick is on the grid, none missed
    (0.4, 0.0, 0),
    (0.0, 2.3, 2),  # a stall of 2.3 periods: rcl skips the two ticks it was late for
    (0.6, 3.8, 3),
])
def test_a_late_tick_is_not_a_missed_tick(late_periods, stall_periods, missed):
    # 1 kHz, 20 ticks due at k ms; tick 5 runs late_periods late; from tick 10 on, the
    # executor was held for stall_periods: the ticks due in the stall that rcl skips do not
    # run, the first after it runs late by the stall's fraction of a period.
    started = []
    for k in range(20):
        at = k * MS + (late_periods * MS if k == 5 else 0)
        if k >= 10 and stall_periods:
            stalled_until = 10 * MS + stall_periods * MS
            if at < stalled_until - MS:
                continue  # due during the stall and already overdue at its end: skipped
            at = max(at, stalled_until)
        started.append(int(at))
    ticks = np.array(started, dtype=np.int64)
    assert skipped_ticks(ticks, MS) == missed == 20 - len(started)
    log = log_of(started, [t + 20_000 for t in started], [0.0] * len(started),
                 used=[[0.0, 0.0, 0.0]] * len(started),
                 inputs=('reference', 'plant_output', 'model_output'))
    other = log_of([k * MS for k in range(20)], [k * MS for k in range(20)], [0.0] * 20)
    metrics = loop_metrics({'plant': other, 'controller': log, 'reference_generator': other,
                            'reference_model': other}, (0, 20 * MS), 1000.0)
    assert metrics['missed_ticks'] == missed
    assert metrics['missed_ticks_pct'] == pytest.approx(100 * missed / 20)


def ticks_at(times_ms):
    """Return tick start times, given in milliseconds, as the log's nanoseconds."""
    return np.array([round(t * MS) for t in times_ms], dtype=np.int64)


@pytest.mark.parametrize('times_ms, window_ms, missed', [
    # 1 kHz, ticks 50 us after the grid instant at k ms, k = 0..9, unless said
    ([k + 0.05 for k in range(9)] + [9.75], None, 0),  # the last one 0.7 of a period late
    ([0.75] + [k + 0.05 for k in range(1, 10) if k != 4], None, 1),  # the first late, 4 skipped
    ([k + 0.05 for k in range(10) if k != 6] + [7.6], None, 1),  # 6 skipped, two in 7's period
    ([k + 0.05 for k in range(5)], (0, 10), 5),  # stopped after 4 ms of a 10 ms window
    ([k + 0.05 for k in range(3, 10)], (0, 10), 3),  # started 3 ms into the window
    ([k + 0.05 for k in range(10)], (0, 10), 0),
    ([], (0, 10), 10),
])
def test_missed_ticks_are_the_periods_of_the_grid_without_a_tick(times_ms, window_ms, missed):
    window = None if window_ms is None else (window_ms[0] * MS, window_ms[1] * MS)
    assert skipped_ticks(ticks_at(sorted(times_ms)), MS, window) == missed


@pytest.mark.parametrize('skipped', [(), (100, 101, 500), tuple(range(1000, 1100, 7))])
def test_a_loaded_timers_late_ticks_are_counted_in_their_own_periods(skipped):
    # 500 Hz, 2000 ticks due at k * 2 ms, each late by 0 to 0.6 of a period with the most
    # at 0.2 (a loaded process: its ticks wait behind other nodes' callbacks), those in
    # `skipped` not run: the missed ticks are exactly those, however late the rest are
    period = 2 * MS
    rng = np.random.default_rng(7)
    late = np.clip(rng.gamma(3.0, 0.1, 2000), 0.0, 0.6)
    assert np.median(late) > 0.2  # (most ticks well after the grid, some right on it)
    started = np.array([round((k + late[k]) * period) for k in range(2000)
                        if k not in skipped], dtype=np.int64)
    assert skipped_ticks(started, period) == len(skipped)
    window = (0, 2000 * period)
    assert skipped_ticks(started, period, window) == len(skipped)


def fewest_missed(started, period, window=None):
    """Count as the oracle: every tick's phase tried as the grid's, one at a time."""
    fewest = None
    for instant_ns in started:
        periods = [math.floor((t - instant_ns) / period + 1e-6) for t in started]
        missed = periods[-1] - periods[0] + 1 - len(set(periods))
        if window is not None:
            first = instant_ns + periods[0] * period
            last = instant_ns + periods[-1] * period
            missed += max(math.floor((first - window[0]) / period), 0)
            missed += max(math.floor((window[1] - last) / period - 0.5), 0)
        fewest = missed if fewest is None else min(fewest, missed)
    return fewest


@pytest.mark.parametrize('seed', range(6))
def test_the_grid_phase_is_the_one_with_the_fewest_missed_ticks(seed):
    # 1 kHz, ticks late by up to 0.95 of a period, some skipped, some doubled (an input
    # trigger), in a window that starts early and ends late: the count is the oracle's
    rng = np.random.default_rng(seed)
    due = [k for k in range(300) if rng.random() > 0.05]
    started = sorted({round((k + rng.uniform(0.0, 0.95)) * MS) for k in due}
                     | {round((k + rng.uniform(0.0, 0.95)) * MS) for k in due[::40]})
    window = (-3 * MS, 305 * MS)
    ticks = np.array(started, dtype=np.int64)
    assert skipped_ticks(ticks, MS) == fewest_missed(started, MS)
    assert skipped_ticks(ticks, MS, window) == fewest_missed(started, MS, window)


@pytest.mark.parametrize('seed', range(4))
def test_ticks_within_the_rounding_of_their_instants_are_counted_as_the_oracle_counts(seed):
    # 100 Hz, ticks within 5 ns either side of their instants (the tolerance is 10 ns), a
    # few late, some skipped, in a window
    period = 10 * MS
    rng = np.random.default_rng(100 + seed)
    due = [k for k in range(200) if rng.random() > 0.03]
    started = sorted({k * period + int(rng.integers(-5, 6))
                      + (int(rng.uniform(0, 0.9) * period) if rng.random() < 0.1 else 0)
                      for k in due})
    ticks = np.array(started, dtype=np.int64)
    window = (-period // 3, 200 * period + period // 3)
    assert skipped_ticks(ticks, period) == fewest_missed(started, period)
    assert skipped_ticks(ticks, period, window) == fewest_missed(started, period, window)


@pytest.mark.parametrize('started', [
    [0, 19_999_995],  # 5 ns before the instant two periods on: in its period, one missed
    [0, 10_000_000, 29_999_999, 40_000_000],
    [3, 10_000_002, 20_000_001, 29_999_996],
])
def test_a_tick_a_hair_before_an_instant_across_the_period_s_wrap_is_in_its_period(started):
    period = 10 * MS
    assert skipped_ticks(np.array(started, dtype=np.int64), period) == \
        fewest_missed(started, period)


def test_a_node_that_ticked_once_in_the_window_missed_the_rest():
    every = log_of([k * MS for k in range(10)], [k * MS + 10_000 for k in range(10)],
                   [float(k) for k in range(10)])
    controller = log_of([k * MS + 300_000 for k in range(10)],
                        [k * MS + 310_000 for k in range(10)], [0.0] * 10,
                        used=[[0.0, float(k), 0.0] for k in range(10)],
                        inputs=('reference', 'plant_output', 'model_output'))
    once = log_of([4 * MS], [4 * MS], [0.0])
    metrics = loop_metrics({'plant': every, 'controller': controller,
                            'reference_generator': once, 'reference_model': every},
                           (0, 10 * MS), 1000.0)
    assert metrics['missed_ticks'] == 0
    assert metrics['worst_node_missed_ticks_pct'] == pytest.approx(100 * 9 / 10)


def test_lesson_program_is_loaded_from_the_lesson_text(tmp_path):
    text = tmp_path / 'lesson.txt'
    text.write_text('Lesson\n\nChapter13_Lesson1.py\n\n# Chapter13_Lesson1.py\n'
                    'from __future__ import annotations\n'
                    'from dataclasses import dataclass\n'
                    '@dataclass(frozen=True)\n'
                    'class Configuration:\n'
                    '    final_time: float = 0.01\n'
                    '    step: float = 0.002\n'
                    'def rk4_step(t, state, cfg):\n'
                    '    return state + 1.0\n'
                    'def main():\n'
                    '    raise SystemExit("main must not run")\n'
                    'if __name__ == "__main__":\n'
                    '    main()\n'
                    '\n12. C++ Implementation\n\nint main() {}\n')
    run = lesson_program.lesson_program(text)
    assert list(run()) == [5.0, 5.0, 5.0, 5.0]  # 6 grid points, 5 steps


def test_core_section_writes_json_and_markdown(tmp_path, capsys):
    output, report = tmp_path / 'b.json', tmp_path / 'b.md'
    assert main(['--sections', 'core', '--repeat', '1', '--no-compare', '--output',
                 str(output), '--markdown', str(report)]) == 0
    core = json.loads(output.read_text())['core']
    assert core['lesson_reference'] == "the lesson's method (RK4, NumPy per step)"
    assert 0 < core['controller_tick_us'] < 1000
    assert core['offline_run_s'] > 0 and core['lesson_run_s'] > 0
    assert core['speedup'] == pytest.approx(core['lesson_run_s'] / core['offline_run_s'])
    assert '## Pure core' in report.read_text()
    assert '## Pure core' in capsys.readouterr().out


@pytest.mark.parametrize('args, message', [
    (['--rates', '0'], 'every rate must be in (0, 10000] Hz'),
    (['--sections', 'core,speed'], "unknown sections ['speed']"),
    (['--repeat', '0'], "'0' must be >= 1"),
    (['--wall-duration', '-1'], "'-1' must be a finite number > 0"),
    (['--budget-rate', '50,100'], "'50,100' is not a number"),
    (['--fleet-sizes', '2,1'], "'2,1': the fleet sizes must increase"),
    (['--fleet-sizes', '1,1'], "'1,1': the fleet sizes must increase"),
    (['--fleet-sizes', '0,4'], "'0,4': every fleet size must be in 1..64 loops"),
    (['--fleet-sizes', '1,x'], "'1,x' is not a comma-separated list of whole numbers"),
    (['--fleet-rate', '0'], "'0' must be a finite number > 0"),
    (['--fleet-duration', 'nan'], "'nan' must be a finite number"),
])
def test_bad_options_are_refused(args, message, capsys):
    with pytest.raises(SystemExit) as caught:
        main(args)
    assert caught.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize('option, where, problem', [
    ('--output', 'missing/b.json', 'its directory {tmp}/missing does not exist'),
    ('--output', 'dir', 'is a directory'),
    ('--markdown', 'file/b.md', 'its directory {tmp}/file is not a directory'),
])
def test_an_output_that_cannot_be_written_is_refused_before_measuring(
        tmp_path, capsys, monkeypatch, option, where, problem):
    # it was found after the sections ran, their figures lost to a traceback
    from direct_str_ros.tools import benchmark
    monkeypatch.setattr(benchmark, 'measure', lambda *args: pytest.fail('measured'))
    (tmp_path / 'dir').mkdir()
    (tmp_path / 'file').write_text('')
    path = tmp_path / where
    with pytest.raises(SystemExit) as caught:
        main(['--sections', 'core', '--no-compare', option, str(path)] +
             (['--output', str(tmp_path / 'ok.json')] if option != '--output' else []))
    assert caught.value.code == 2
    assert f'{option} {path}: {problem.format(tmp=tmp_path)}' in capsys.readouterr().err


def test_missing_lesson_file_is_refused(tmp_path, capsys):
    assert lesson_program.main(['--sections', 'core', '--lesson',
                                str(tmp_path / 'none.txt')]) == 2
    assert 'no such file' in capsys.readouterr().err


def test_the_lessons_program_is_the_reference_of_the_core_section(tmp_path):
    text = tmp_path / 'lesson.txt'
    text.write_text('# Chapter13_Lesson1.py\nfrom dataclasses import dataclass\n'
                    '@dataclass(frozen=True)\nclass Configuration:\n'
                    '    final_time: float = 0.01\n    step: float = 0.002\n'
                    'def rk4_step(t, state, cfg):\n    return state + 1.0\n'
                    '\n12. C++ Implementation\n')
    output = tmp_path / 'b.json'
    assert lesson_program.main(['--lesson', str(text), '--sections', 'core', '--repeat', '1',
                                '--no-compare', '--output', str(output)]) == 0
    core = json.loads(output.read_text())['core']
    assert core['lesson_reference'] == "the lesson's program (lesson.txt), its RK4 loop"


@pytest.mark.slow
def test_every_section_runs_on_the_real_nodes(tmp_path):
    """A short run of each section: the benchmark works end to end (numbers not judged)."""
    output = tmp_path / 'b.json'
    assert main(['--sections', 'lockstep,budget,wall,profile,sweep,soak', '--repeat', '1',
                 '--rates', '200', '--lockstep-duration', '0.5', '--wall-duration', '0.5',
                 '--sweep-grid', '3', '--soak-duration', '12', '--no-compare', '--output',
                 str(output), '--markdown', str(tmp_path / 'b.md')]) == 0
    results = json.loads(output.read_text())
    assert results['budget']['ticks'] == 249 and results['budget']['rate_hz'] == 500.0
    assert [(row['mode'], row['executor'], row.get('law')) for row in results['lockstep']] == [
        ('one process', 'events', None), ('one process', 'single', None),
        ('one per node', 'events', None), ('one per node', 'single', None),
        ('one process', 'events', 'direct_str')]  # Example 3.7 (config/), the study's ticks
    assert all(row['wall_s'] > 0 for row in results['lockstep'])
    assert (results['lockstep'][-1]['rate_hz'], results['lockstep'][-1]['ticks']) == (2.0, 250)
    assert [(row['mode'], row['trigger']) for row in results['wall']] == [
        ('one process', 'timer'), ('one process', 'input'), ('one process', 'timer'),
        ('one per node', 'timer'), ('one per node', 'input')]
    for row in results['wall']:
        assert row['rate_hz'] == 200.0
        assert row['achieved_rate_hz'] > 0
        assert row['latency_samples'] > 0
        assert row['controller_offset_us'] == (1250.0 if row['trigger'] == 'timer' else 0.0)
    assert results['profile'] and results['profile'][0]['calls'] > 0
    assert results['hop']['hops'] == 20000 and results['hop']['hop_us'] > 0
    assert results['hop']['run_values']['hop_us'] == [results['hop']['hop_us']]
    assert results['sweep']['run_values']['command_wall_s'] == [
        results['sweep']['command_wall_s']]
    assert results['sweep']['runs'] == 9 and results['sweep']['runs_wall_s'] > 0
    assert 'ratio' not in results['sweep']  # no reference program given
    soak = results['soak']
    assert len(soak['times_s']) >= 2
    assert all(len(series) == len(soak['times_s']) for series in soak['rss_mib'].values())
    assert all(soak['achieved_rate_hz'][name] for name in soak['rss_mib'])
    assert '## Soak' in (tmp_path / 'b.md').read_text()


@pytest.mark.slow
def test_the_sweep_is_timed_side_by_side_with_the_reference_program(tmp_path):
    # a stand-in for the lesson's program: it must run in its own directory, once per sweep
    program = tmp_path / 'program.py'
    program.write_text("from pathlib import Path\nPath('ran').write_text('yes')\n")
    result = bench_sweep(2, tmp_path / 'sweep', 2, [sys.executable, str(program)])
    values = result['run_values']
    assert len(values['lesson_program_s']) == 2 and len(values['runs_wall_s']) == 2
    assert sorted((tmp_path / 'sweep').glob('lesson_*/0/ran')) == [
        tmp_path / 'sweep' / f'lesson_{index}' / '0' / 'ran' for index in range(2)]
    assert result['lesson_program_s'] == float(np.median(values['lesson_program_s']))
    assert result['ratio'] == result['runs_wall_s'] / result['lesson_program_s']
    assert values['ratio'] == [runs / program for runs, program in zip(
        values['runs_wall_s'], values['lesson_program_s'])]
    machine = dict.fromkeys(('date', 'cpu', 'cores', 'system', 'python', 'rclpy', 'rmw'), '-')
    report = markdown({'machine': machine, 'repeat': 2, 'sweep': result})
    assert f"| {result['lesson_program_s']:.2f} | {result['ratio']:.1f} |" in report


def test_median_of_runs_is_taken_per_measurement():
    runs = [{'a': 1.0, 'cpu': {'x': 3.0}}, {'a': 5.0, 'cpu': {'x': 1.0}},
            {'a': 2.0, 'cpu': {'x': 2.0}}]
    assert median_of(runs) == {'a': 2.0, 'cpu': {'x': 2.0}}


CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_the_self_tuner_s_configuration_is_read_as_run_scenario_reads_it():
    import yaml
    book = yaml.safe_load((CONFIG / 'astrom_wittenmark_3_7.yaml').read_text())
    table, shared, rate = str_configuration(CONFIG / 'astrom_wittenmark_3_7.yaml')
    assert rate == book['/**']['ros__parameters']['rate_hz'] == 2.0
    assert table['controller']['law'] == 'direct_str' and 'rate_hz' in shared


@pytest.mark.parametrize('name, message', [
    ('missing.yaml', 'cannot read parameter file'),
    ('lesson_study.yaml', 'does not set law: direct_str')])
def test_a_bad_self_tuner_configuration_is_refused_before_measuring(tmp_path, capsys, name,
                                                                    message):
    path = CONFIG / name if (CONFIG / name).is_file() else tmp_path / name
    with pytest.raises(SystemExit) as caught:
        main(['--sections', 'lockstep', '--str-params', str(path), '--no-compare',
              '--lockstep-duration', '0.1', '--output', str(tmp_path / 'b.json')])
    assert caught.value.code == 2
    error = capsys.readouterr().err
    assert f'--str-params {path}: ' in error and message in error
    assert not (tmp_path / 'b.json').exists()  # nothing measured, nothing written
