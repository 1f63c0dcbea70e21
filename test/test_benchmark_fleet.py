"""The benchmark's fleet section: N namespaced loops on wall-clock time, each measured alone."""

import json
import math

from direct_str_ros.tools.benchmark import main
from direct_str_ros.tools.benchmark_compare import compare
from direct_str_ros.tools.benchmark_fleet import (bench_fleet_one_process, bench_fleet_processes,
                                                  fleet_metrics, largest_fleet)
from direct_str_ros.tools.benchmark_wall import offsets
import numpy as np
import pytest
from test_benchmark import fewest_missed, log_of

MS = 1_000_000
NODE_NAMES = ('reference_generator', 'reference_model', 'plant', 'controller')


# -- oracles: the definitions, written out plainly -----------------------------------------

def missed_and_ticks(started, window, period_ns):
    """Count the controller's ticks in the window and the ticks due there that did not run."""
    ticks = [int(t) for t in started if window[0] <= t <= window[1]]
    if not ticks:
        return int((window[1] - window[0]) // period_ns), 0
    return fewest_missed(ticks, period_ns, window), len(ticks)


def latencies_us(plant, controller, window):
    """Return, per controller tick, the time from the plant publishing the y it used."""
    column = [str(name) for name in controller['inputs']].index('plant_output')
    result = []
    for used, started, done in zip(controller['used'][:, column], controller['started_ns'],
                                   controller['published_ns']):
        if not window[0] <= started <= window[1] or math.isnan(used):
            continue
        sent = [int(at) for value, at in zip(plant['output'], plant['published_ns'])
                if value == used and at <= done]
        if sent:
            result.append((int(done) - max(sent)) / 1e3)
    return result


def synthetic_loop(skipped, controller_lag_ns, ticks=10):
    """Return a 1 kHz loop: the plant publishes y = k at k ms; the controller skips ``skipped``."""
    plant = log_of([k * MS for k in range(ticks)], [k * MS + 30_000 for k in range(ticks)],
                   [float(k) for k in range(ticks)])
    started = [k * MS + controller_lag_ns for k in range(ticks) if k not in skipped]
    controller = log_of(started, [t + 10_000 for t in started], [0.0] * len(started),
                        used=[[0.0, float(t // MS), 0.0] for t in started],
                        inputs=('reference', 'plant_output', 'model_output'))
    other = log_of([k * MS for k in range(ticks)], [k * MS for k in range(ticks)],
                   [0.0] * ticks)
    return {'reference_generator': other, 'reference_model': other, 'plant': plant,
            'controller': controller}


# -- the largest fleet, on synthetic figures -------------------------------------------------

@pytest.mark.parametrize('missed, largest', [
    ({1: 0.0, 2: 0.05, 4: 0.09, 8: 0.2, 16: 3.0}, 4),
    ({1: 0.0, 2: 0.0, 4: 0.0}, 4),                  # every size holds: the largest measured
    ({1: 0.5, 2: 0.0}, 0),                          # not even one loop
    ({8: 0.0, 1: 0.0, 4: 0.3, 2: 0.0}, 2),          # taken in increasing order
    ({1: 0.0, 2: 0.2, 4: 0.0}, 1),                  # a pass after a failure does not count
    ({1: 0.0, 2: 0.1}, 1),                          # the limit itself is not under it
    ({1: 0.0, 2: math.nan, 4: 0.0}, 1),             # not measured: not held
])
def test_the_largest_fleet_is_the_last_size_before_the_first_failure(missed, largest):
    assert largest_fleet(missed) == largest


def test_the_limit_can_be_chosen():
    assert largest_fleet({1: 0.5, 2: 0.9, 4: 1.5}, limit=1.0) == 2


# -- fleet figures from each loop's own logs, synthetic ----------------------------------------

def test_fleet_figures_come_from_each_loops_own_logs():
    loops = {'/loop_1': synthetic_loop({3}, 300_000), '/loop_2': synthetic_loop((), 600_000),
             '/loop_3': synthetic_loop({2, 5, 6}, 200_000)}
    window = (0, 10 * MS)
    fleet = fleet_metrics(loops, window, 1000.0)
    assert fleet['loops'] == 3 and fleet['loops_ticked'] == 3
    missed, ticks = 0, 0
    for namespace, logs in loops.items():
        own_missed, own_ticks = missed_and_ticks(logs['controller']['started_ns'], window, MS)
        loop = fleet['per_loop'][namespace]
        assert loop['missed_ticks'] == own_missed and loop['ticks'] == own_ticks
        assert loop['missed_ticks_pct'] == pytest.approx(
            100 * own_missed / (own_ticks + own_missed))
        lat = latencies_us(logs['plant'], logs['controller'], window)
        assert loop['latency_samples'] == len(lat)
        assert loop['latency_p99_us'] == pytest.approx(np.percentile(lat, 99))
        missed, ticks = missed + own_missed, ticks + own_ticks
    assert (missed, ticks) == (4, 26)
    assert fleet['missed_ticks_pct'] == pytest.approx(100 * missed / (missed + ticks))
    assert fleet['worst_loop_missed_ticks_pct'] == pytest.approx(100 * 3 / 10)
    # lags 300, 600, 200 us, published 10 us after the tick, y 30 us after the plant's tick
    assert fleet['latency_p50_us'] == pytest.approx(280.0)
    assert fleet['latency_p99_us'] == pytest.approx(580.0)
    assert fleet['period_error_p99_pct'] == max(
        loop['period_error_p99_pct'] for loop in fleet['per_loop'].values())


def test_a_loop_that_never_ticked_missed_every_tick_of_the_window():
    loops = {'/loop_1': synthetic_loop((), 300_000),
             '/loop_2': synthetic_loop(set(range(10)), 300_000)}
    fleet = fleet_metrics(loops, (0, 10 * MS), 1000.0)
    starved = fleet['per_loop']['/loop_2']
    assert set(starved) == set(fleet['per_loop']['/loop_1'])  # the same keys, for medians
    assert starved['ticks'] == 0 and starved['missed_ticks'] == 10
    assert starved['missed_ticks_pct'] == 100.0
    assert fleet['loops_ticked'] == 1
    assert fleet['missed_ticks_pct'] == pytest.approx(100 * 10 / 20)
    assert fleet['latency_p99_us'] == pytest.approx(280.0)  # the loop that ran


# -- on the real nodes -----------------------------------------------------------------------

@pytest.mark.parametrize('bench, executor', [(bench_fleet_one_process, 'events'),
                                             (bench_fleet_processes, 'events')],
                         ids=['one process', 'one per loop'])
def test_every_loop_is_measured_from_its_own_timing_logs(bench, executor, tmp_path):
    from direct_str_ros.nodes.tick_log import load
    rate = 50.0
    result = bench(2, rate, 2.0, executor, tmp_path)
    window = result['window_ns']
    assert result['loops'] == 2 and result['loops_ticked'] == 2
    assert sorted(result['per_loop']) == ['/loop_1', '/loop_2']
    missed, ticks = 0, 0
    for namespace in ('/loop_1', '/loop_2'):
        logs = {name: load(tmp_path / f"{namespace.strip('/')}.{name}.npz")
                for name in NODE_NAMES}
        # the files are this loop's: its nodes published in its namespace
        published = {str(topic) for topic, _ in logs['controller']['publishers']}
        assert f'{namespace}/control' in published
        started = logs['controller']['started_ns']
        own_missed, own_ticks = missed_and_ticks(started, window, 1e9 / rate)
        assert own_ticks > 0  # the loop's controller ticked
        loop = result['per_loop'][namespace]
        assert loop['ticks'] == own_ticks
        assert loop['missed_ticks'] == own_missed
        lat = latencies_us(logs['plant'], logs['controller'], window)
        assert loop['latency_samples'] == len(lat) > 0
        assert loop['latency_p50_us'] == pytest.approx(np.percentile(lat, 50))
        assert loop['latency_p99_us'] == pytest.approx(np.percentile(lat, 99))
        missed, ticks = missed + own_missed, ticks + own_ticks
    assert result['missed_ticks'] == missed and result['ticks'] == ticks
    assert result['missed_ticks_pct'] == pytest.approx(100 * missed / (missed + ticks))
    assert result['cpu_s_per_s'] > 0


def test_the_bare_timers_are_measured_as_a_fleet_is(monkeypatch):
    import time
    import direct_str_ros.tools.benchmark_fleet as fleet
    from rclpy.node import Node
    started = []  # every timer's tick starts, by the timer's node, as the timers see them
    real_create = Node.create_timer

    def create_timer(node, period, callback, *args, **kwargs):
        def noted():
            started.append((node.get_fully_qualified_name(), time.monotonic_ns()))
            callback()
        return real_create(node, period, noted, *args, **kwargs)
    monkeypatch.setattr(Node, 'create_timer', create_timer)
    rate = 50.0
    result = fleet.bench_bare_timers(2, rate, 2.0, 'events', None)
    window = result['window_ns']
    assert result['loops'] == 2 and result['loops_ticked'] == 2
    # the ticks due at the same instants share one timer, as the loops' nodes do: one for
    # the plant's phase (the first node's on it), one for the controllers'
    assert {who for who, _ in started} == {
        '/loop_1/bare_reference_generator', '/loop_1/bare_controller'}
    timers = {name: [t for who, t in started if who == f'/loop_1/bare_{name}']
              for name in ('reference_generator', 'controller')}
    # (a timer's one-shot start on its grid point, noted too, is long before the window)
    controller = [t for t in timers['controller'] if window[0] <= t <= window[1]]
    own_missed, own_ticks = missed_and_ticks(controller, window, 1e9 / rate)
    for namespace in ('/loop_1', '/loop_2'):
        loop = result['per_loop'][namespace]
        assert loop['ticks'] == own_ticks > 0
        assert loop['missed_ticks'] == own_missed
        assert math.isnan(loop['latency_p50_us']) and loop['latency_samples'] == 0
    # the controllers' timer is phased as a loop's controller is, after the plant's: the
    # grid of each is where its earliest ticks start (a tick is never early, often late)
    plant = [t for t in timers['reference_generator'] if window[0] <= t <= window[1]]
    period = 1e9 / rate

    def grid_phase(ticks):
        return np.quantile([((t - plant[0] + period / 2) % period - period / 2) / period
                            for t in ticks], 0.1)
    lag = grid_phase(controller) - grid_phase(plant)
    assert lag == pytest.approx(offsets(rate)['controller'] * rate, abs=0.1)
    assert result['missed_ticks'] == 2 * own_missed and result['ticks'] == 2 * own_ticks
    assert result['cpu_s_per_s'] > 0


def test_the_bare_timers_refuse_real_time_scheduling():
    from direct_str_ros.tools.benchmark_fleet import bench_bare_timers
    with pytest.raises(ValueError, match=r'realtime 50.*0 only'):
        bench_bare_timers(1, 50.0, 1.0, 'events', None, realtime=50)


def test_the_fleet_section_reports_every_way_and_size(tmp_path, capsys):
    output, report = tmp_path / 'b.json', tmp_path / 'b.md'
    assert main(['--sections', 'fleet', '--fleet-sizes', '1,2', '--fleet-rate', '50',
                 '--fleet-duration', '2', '--repeat', '1', '--no-compare', '--output',
                 str(output), '--markdown', str(report)]) == 0
    result = json.loads(output.read_text())
    fleet = result['fleet']
    assert (fleet['rate_hz'], fleet['sizes'], fleet['limit_pct']) == (50.0, [1, 2], 0.1)
    ways = [('one process', 'events'), ('one process', 'single'), ('one per loop', 'events'),
            ('bare timers', 'events')]
    assert [(row['mode'], row['executor'], row['loops']) for row in fleet['rows']] == [
        (*way, loops) for way in ways for loops in (1, 2)]
    for row in fleet['rows']:
        assert sorted(row['per_loop']) == [f'/loop_{i}' for i in range(1, row['loops'] + 1)]
        assert row['loops_ticked'] == row['loops']
        assert row['run_values']['missed_ticks_pct'] == [row['missed_ticks_pct']]
    for way, best in zip(ways, fleet['largest']):
        assert (best['mode'], best['executor']) == way
        measured = {row['loops']: row['missed_ticks_pct'] for row in fleet['rows']
                    if (row['mode'], row['executor']) == way}
        expected = 0
        for loops in (1, 2):
            if not measured[loops] < 0.1:
                break
            expected = loops
        assert best['loops'] == expected and best['runs'] == [expected]
    text = report.read_text()
    assert '## Fleets: N loops at 50 Hz on wall-clock time' in text
    assert '**The largest fleet under 0.1% missed ticks at 50 Hz**' in text
    assert '## Fleets' in capsys.readouterr().out
    # the comparison with a stored result knows the section's figures
    names = [row['figure'] for row in compare(result, result)]
    assert 'fleet, one process, events, 2 loops, 50 Hz: missed_ticks_pct' in names
    assert 'fleet, one per loop, events, 50 Hz: the largest N under 0.1% missed ticks' in names
    # the control's row: its figures, and nothing for the latency it has not got
    assert 'fleet, bare timers, events, 1 loops, 50 Hz: missed_ticks_pct' in names
    assert 'fleet, bare timers, events, 1 loops, 50 Hz: latency_p50_us' not in names
    bare = [line for line in text.splitlines() if line.startswith('| bare timers |')]
    assert len(bare) == 2 and all(line.split(' | ')[6] == '-' for line in bare)


def test_a_figure_not_measured_is_a_dash_in_the_table_whether_nan_or_read_back_as_null():
    from direct_str_ros.tools.benchmark_fleet import fleet_markdown

    def row(loops, latency, error):
        return {'mode': 'one process', 'executor': 'single', 'loops': loops,
                'run_values': {'missed_ticks_pct': [100.0]},
                'worst_loop_missed_ticks_pct': 100.0, 'period_error_p99_pct': error,
                'latency_p50_us': latency, 'latency_p99_us': latency, 'cpu_s_per_s': 1.0}
    fleet = {'rate_hz': 500.0, 'limit_pct': 0.1, 'duration_s': 5.0, 'repeat': 1,
             'rows': [row(1, math.nan, math.nan), row(2, None, None), row(4, 250.0, 12.5)],
             'largest': []}
    lines = [line for line in fleet_markdown(fleet) if line.startswith('| one process')]
    assert [line.split(' | ')[5:7] for line in lines] == [['-', '-'], ['-', '-'],
                                                          ['12.5', '250 / 250']]
