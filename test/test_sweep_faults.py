"""sweep: outputs checked before any run, kept on a late failure; huge grids refused unmade."""

import csv
import json
from pathlib import Path
import resource
import subprocess
import sys

from direct_str_ros.tools import sweep
from helpers import tmpfs
import numpy as np
import pytest

SWEEP = str(Path(sys.executable).parent / 'sweep')
#: six short runs over two parameters: a heat map, as in test_sweep.py
SMALL = ['--vary', 'controller.gamma_y=1:2:2', '--vary', 'measurement_delay=0,10,60',
         '--duration', '3', '--rate', '100', '--rms-from', '1', '--jobs', '1']
#: the address space a sweep process may use: a small sweep needs about 0.9 GiB (numba and
#: matplotlib loaded); the refused grids below would need 745 GiB and 4.4 GB
ADDRESS_SPACE = 2 << 30


@pytest.mark.parametrize('name', ['sweep.csv', 'sweep.png', 'sweep.json', 'sweep.csv.partial'])
def test_a_directory_in_the_way_of_an_output_is_refused_before_any_run(
        tmp_path, capsys, monkeypatch, name):
    (tmp_path / name).mkdir()

    def no_run(*args, **kwargs):
        raise AssertionError('a run started although an output cannot be written')

    monkeypatch.setattr(sweep, 'run_all', no_run)
    assert sweep.main(SMALL + ['--output-dir', str(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [
        f'sweep: error: {tmp_path / name} is a directory: cannot write the result there']
    assert captured.out == ''  # no progress, no summary
    assert sorted(path.name for path in tmp_path.iterdir()) == [name]


def test_an_output_dir_that_is_a_file_is_refused_in_one_line(tmp_path, capsys):
    (tmp_path / 'out').write_text('')
    assert sweep.main(SMALL + ['--output-dir', str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f'sweep: error: --output-dir {tmp_path / "out"}: not a directory']


def test_on_a_full_disk_the_csv_is_kept_whole_and_the_failure_is_one_line(tmp_path):
    reference = tmp_path / 'reference'
    assert sweep.main(SMALL + ['--output-dir', str(reference), '--quiet']) == 0
    csv_size = (reference / 'sweep.csv').stat().st_size
    json_size = (reference / 'sweep.json').stat().st_size
    png_size = (reference / 'sweep.png').stat().st_size
    # 16 KiB, four pages: the figure of an earlier sweep, the CSV and the JSON take a page
    # each, the new figure needs more than the one left
    assert csv_size <= 4096 and json_size <= 4096 and png_size > 4096
    with tmpfs(tmp_path / 'full', 'size=16k') as full:
        (full / 'sweep.png').write_bytes(b'an earlier figure')
        result = subprocess.run([SWEEP, *SMALL, '--output-dir', str(full), '--quiet'],
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 3, result.stderr
        assert result.stderr.splitlines() == [
            f'sweep: error: cannot write {full / "sweep.png"}: [Errno 28] No space left on '
            f'device; the results are in {full / "sweep.csv"} (the sweep.png of an earlier '
            'sweep removed)'], result.stderr
        assert (full / 'sweep.csv').read_bytes() == (reference / 'sweep.csv').read_bytes()
        with open(full / 'sweep.csv', newline='', encoding='utf-8') as file:
            assert len(list(csv.DictReader(file))) == 6
        assert json.loads((full / 'sweep.json').read_text())['runs'] == 6
        assert sorted(path.name for path in full.iterdir()) == ['sweep.csv', 'sweep.json']
        assert f'Wrote {full / "sweep.csv"}, {full / "sweep.json"}' in result.stdout


def test_a_full_disk_found_before_the_runs_is_refused(tmp_path):
    with tmpfs(tmp_path / 'full', 'size=4k') as full:
        (full / 'filler').write_bytes(b'x' * 4096)
        result = subprocess.run([SWEEP, *SMALL, '--output-dir', str(full)],
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 2, result.stderr
        assert result.stderr.splitlines() == [
            f'sweep: error: cannot write {full / "sweep.csv"}: [Errno 28] No space left on '
            'device'], result.stderr
        assert sorted(path.name for path in full.iterdir()) == ['filler']


def _limit_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def run_limited(args):
    """Run sweep with its address space limited to :data:`ADDRESS_SPACE`."""
    return subprocess.run([SWEEP, *args], capture_output=True, text=True, timeout=300,
                          preexec_fn=_limit_address_space)


def test_a_small_sweep_runs_within_the_address_space_limit(tmp_path):
    result = run_limited(SMALL + ['--output-dir', str(tmp_path), '--quiet'])
    assert result.returncode == 0, result.stderr
    assert (tmp_path / 'sweep.png').is_file()


def test_runs_whose_columns_do_not_fit_in_memory_are_refused_before_any_run(
        tmp_path, capsys, monkeypatch):
    # a run holds every tick's columns; --duration 1e9 at 500 Hz once asked NumPy for 29 TiB
    from direct_str_ros.offline.sampled_loop import scenario_columns, Scenario
    from direct_str_ros.tools import sweep
    pages = {'SC_PAGE_SIZE': 4096, 'SC_PHYS_PAGES': 2**18}  # a machine of 1 GiB
    monkeypatch.setattr(sweep.os, 'sysconf', lambda name: pages[name])
    columns = len(scenario_columns(Scenario())) + 2
    ticks = 2**30 * 0.5 // (columns * 8) // 500  # seconds at 500 Hz that half of 1 GiB holds
    out = tmp_path / 'out'
    assert sweep.main(['--vary', 'controller.gamma_r=1,2', '--jobs', '1', '--duration',
                       str(ticks + 1), '--output-dir', str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f'sweep: error: a run of {ticks + 1:g} s at 500 Hz (') and \
        'GiB of columns; at most 0.5 GiB each for 1 workers here (half of the 1 GiB of ' \
        'memory): shorten --duration or lower the rate' in error, error
    assert not out.exists() or not any(out.iterdir())
    assert sweep.main(['--vary', 'controller.gamma_r=1', '--jobs', '1', '--duration', '2',
                       '--output-dir', str(out), '--quiet', '--no-plot']) == 0  # fits


@pytest.mark.parametrize('args, message', [
    (['--vary', 'controller.gamma_y=0.5:5:100000000000'],
     'sweep: error: the grid has 100000000000 runs; at most 1000000 (use --random)'),
    (['--vary', 'controller.gamma_y=0.5:5:200000000'],
     'sweep: error: the grid has 200000000 runs; at most 1000000 (use --random)'),
    (['--vary', 'controller.gamma_y=0.5:5:200000', '--vary', 'gamma_r=1:2:200000'],
     'sweep: error: the grid has 40000000000 runs; at most 1000000 (use --random)'),
    (['--vary', 'controller.gamma_y=0.5:5', '--random', '100000000000'],
     "argument --random: '100000000000' must be <= 1000000"),
])
def test_a_huge_grid_is_refused_from_its_counts_within_a_small_address_space(
        tmp_path, args, message):
    result = run_limited(args + ['--output-dir', str(tmp_path)])
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines()[-1].endswith(message), result.stderr
    assert 'Traceback' not in result.stderr and 'allocate' not in result.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize('vary', [
    ['controller.gamma_y=0.5:5:100000000000'],
    ['controller.gamma_y=0.5:5:200000000'],
    ['gamma_y=0.5:5:1000', 'gamma_r=1,2', 'measurement_delay=0:100:1000'],
])
def test_the_run_limit_is_checked_before_any_axis_is_made(monkeypatch, vary):
    made = []
    linspace = np.linspace

    def counted_linspace(start, stop, num=50, **kwargs):
        made.append(num)
        if num > sweep.MAX_RUNS:  # not made: the test would fill the memory
            raise AssertionError(f'an axis of {num} values was being made')
        return linspace(start, stop, num, **kwargs)

    monkeypatch.setattr(np, 'linspace', counted_linspace)
    options = sweep.build_parser().parse_args(
        [part for text in vary for part in ('--vary', text)])
    with pytest.raises(sweep.SweepError, match=f'at most {sweep.MAX_RUNS}'):
        sweep.prepare(options)
    assert made == []  # refused from the counts alone


def test_parse_axis_refuses_a_count_beyond_the_limit_without_making_it(monkeypatch):
    def no_linspace(*args, **kwargs):
        raise AssertionError('an axis beyond the limit was made')

    monkeypatch.setattr(np, 'linspace', no_linspace)
    with pytest.raises(sweep.SweepError, match='2000000 values; a sweep has at most 1000000'):
        sweep.parse_axis('gamma_y=1:2:2000000', None)


@pytest.mark.parametrize('text, values', [
    ('noise_seed=9007199254740993,18446744073709551615', (2**53 + 1, 2**64 - 1)),
    ('noise_seed=1e3,5.0, 7 ', (1000, 5, 7)),
])
def test_whole_numbers_are_taken_exactly_beyond_what_a_float_holds(text, values):
    # through a float, 2**53 + 1 became 2**53: a seed other than the one asked for
    axis, _ = sweep.parse_axis(text, None)
    assert axis.values == values
    assert all(type(value) is int for value in axis.values)


def test_a_whole_number_parameter_refuses_a_fraction_and_a_word():
    with pytest.raises(sweep.SweepError, match='2.5 is not a whole number'):
        sweep.parse_axis('noise_seed=2.5', None)
    with pytest.raises(sweep.SweepError, match="'seven' is not a number"):
        sweep.parse_axis('noise_seed=seven', None)


def test_a_whole_number_range_is_made_exactly():
    # through linspace and 12 digits, 0:9007199254740993:2 ran 9007199254740000
    axis, _ = sweep.parse_axis('noise_seed=0:9007199254740993:2', None)
    assert axis.values == (0, 9007199254740993)
    axis, _ = sweep.parse_axis('noise_seed=10:40:4', None)
    assert axis.values == (10, 20, 30, 40) and all(type(v) is int for v in axis.values)
    assert sweep.parse_axis('measurement_delay=7:9:1', None)[0].values == (7,)
    with pytest.raises(sweep.SweepError, match='0.5 is not a whole number'):
        sweep.parse_axis('measurement_delay=0:1:3', None)


@pytest.mark.parametrize('text, message', [
    ('noise_seed=0:1e30', 'a whole-number range must lie in [-2^63, 2^63 - 1]'),
    ('gamma_y=-1e308:1e308', 'high - low must be finite'),
])
def test_a_random_range_the_generator_cannot_draw_from_is_refused(text, message):
    # (a ValueError traceback from numpy before)
    with pytest.raises(sweep.SweepError, match=f'--vary {text}: ') as caught:
        sweep.parse_axis(text, 2)
    assert message in str(caught.value)


def test_grid_values_closer_than_twelve_digits_are_kept_apart():
    # rounded to 12 significant digits they merged: three runs, all at 1.0
    axis, _ = sweep.parse_axis('controller.gamma_y=1:1.0000000000001:3', None)
    assert len(set(axis.values)) == 3 and axis.values[0] == 1.0
    assert axis.values == tuple(np.linspace(1.0, 1.0000000000001, 3))
    axis, _ = sweep.parse_axis('controller.gamma_y=0:0.5:6', None)
    assert axis.values == (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)  # and the digits stay short


def test_a_rate_the_nodes_refuse_for_their_input_timeout_is_refused(
        tmp_path, capsys, monkeypatch):
    # run_scenario refused 1 Hz with the default input_timeout (0.5 s: two periods are 2 s)
    # while sweep ran it
    monkeypatch.setattr(sweep, 'run_all', lambda *args, **kwargs: pytest.fail('ran'))
    assert sweep.main(['--vary', 'rate_hz=1,10', '--duration', '3', '--quiet', '--no-plot',
                       '--output-dir', str(tmp_path)]) == 2
    assert ("sweep: error: the run with rate_hz=1.0: parameter 'input_timeout' = 0.5 is "
            'invalid: input_timeout must be longer than two sample periods (input_timeout = '
            '0.5 s, 2/rate_hz = 2 s)') in capsys.readouterr().err
    longer = tmp_path / 'longer.yaml'  # (as config/astrom_wittenmark_3_7.yaml gives it)
    longer.write_text('/**:\n  ros__parameters:\n    input_timeout: 5.0\n')
    monkeypatch.setattr(sweep, 'run_all', lambda scenarios, *args, **kwargs: [
        (1.0, 0.0, 0.0, True, None, 0)] * len(scenarios))
    assert sweep.main(['--params-file', str(longer), '--vary', 'rate_hz=1,10', '--duration',
                       '3', '--quiet', '--no-plot', '--output-dir', str(tmp_path)]) == 0
