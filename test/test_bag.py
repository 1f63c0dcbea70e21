"""run_scenario --bag: a rosbag2 (MCAP) that an independent reader opens, sample for sample."""

from pathlib import Path
import subprocess
import sys

from direct_str_ros.tools.processes import read_until, start_node, stop
from direct_str_ros.tools.results import read_csv
from direct_str_ros.tools.scenario import main
from helpers import Driver, spin_until
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest


def read_bag(directory):
    """Read every message of the bag's MCAP file with the mcap library, by topic."""
    (path,) = directory.glob('*.mcap')
    topics: dict[str, list] = {}
    with open(path, 'rb') as file:
        reader = make_reader(file, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
    return topics


def test_the_bag_holds_every_sample_of_the_results(tmp_path):
    out, bag = tmp_path / 'out', tmp_path / 'bag'
    assert main(['--duration', '1.5', '--rate', '100', '--output-dir', str(out), '--quiet',
                 '--no-plot', '--bag', str(bag)]) == 0
    assert (bag / 'metadata.yaml').is_file()
    topics = read_bag(bag)
    columns = read_csv(out / 'results.csv')
    for topic, column in (('/reference', 'reference'), ('/plant_output', 'plant_output'),
                          ('/model_output', 'model_output'), ('/control', 'control'),
                          ('/controller/gain_y', 'gain_y'), ('/controller/gain_r', 'gain_r')):
        stamps, values = zip(*((stamp, message.data) for stamp, message in topics[topic]))
        assert np.array_equal(np.array(values), columns[column]), topic
        assert np.array_equal(np.array(stamps) / 1e9, columns['time']), topic
    clock = [message.clock.sec * 10**9 + message.clock.nanosec for _, message in topics['/clock']]
    assert clock == [k * 10_000_000 for k in range(1, 151)]
    for topic in ('/controller/tracking_error', '/controller/excitation',
                  '/controller/saturation'):
        assert len(topics[topic]) == 150, topic


def test_an_existing_bag_directory_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / 'bag').mkdir()
    assert main(['--duration', '1', '--output-dir', str(tmp_path / 'out'),
                 '--bag', str(tmp_path / 'bag')]) == 2
    assert 'already exists' in capsys.readouterr().err
    assert not (tmp_path / 'out' / 'results.csv').exists()


@pytest.mark.parametrize('name', ['results.png', 'summary.json', 'results.csv.partial'])
def test_a_bag_where_the_run_writes_a_result_is_refused_before_the_run(tmp_path, capsys,
                                                                       name):
    # the bag's directory took the figure's (or the summary's) place: the run went its whole
    # length, then could not write that result (exit 3)
    out = tmp_path / 'out'
    out.mkdir()
    bag = out / '..' / 'out' / name  # however it is spelt
    assert main(['--duration', '1', '--output-dir', str(out), '--bag', str(bag)]) == 2
    assert f'--bag {bag}: is where the run writes {out / name}; give the bag a directory ' \
        'of its own' in capsys.readouterr().err
    assert sorted(out.iterdir()) == []


def test_record_writes_a_wall_clock_loop_until_ctrl_c(ros, tmp_path, processes):
    processes += [start_node(name, '-r', '__ns:=/rec') for name in ('reference_generator',
                                                                    'plant')]
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen([str(Path(sys.executable).parent / 'record'), str(bag),
                                 '--ros-args', '-r', '__ns:=/rec'],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(recorder)
    # explicit conditions, not timing: the recorder announces each topic's first message
    announced: set[str] = set()
    wanted = {'record: recording /rec/reference', 'record: recording /rec/plant_output'}

    def all_announced(line: str) -> bool:
        announced.add(line)
        return wanted <= announced
    read_until(recorder.stdout, all_announced, timeout=60.0)
    driver = ros.node(Driver(ros.context, listen_to=('/rec/reference',)))
    executor = ros.executor(driver)
    spin_until(executor, lambda: len(driver.received['/rec/reference']) >= 20,
               timeout=60.0, what='the loop to run on while recording')
    assert stop([recorder]) == [0]
    (written,) = [line for line in recorder.stdout.read().splitlines() if 'wrote' in line]
    topics = read_bag(bag)
    assert written == f'record: wrote {sum(map(len, topics.values()))} messages to {bag}'
    for topic in ('/rec/reference', '/rec/plant_output'):
        stamps = [stamp for stamp, _ in topics[topic]]
        assert stamps and stamps == sorted(stamps), topic
    assert all(isinstance(message.data, float) for _, message in topics['/rec/reference'])


def test_a_self_tuners_bag_holds_its_estimate_array_per_tick(tmp_path):
    out, bag = tmp_path / 'out', tmp_path / 'bag'
    config = Path(__file__).parents[1] / 'config' / 'astrom_wittenmark_3_7.yaml'
    assert main(['--params-file', str(config), '--duration', '20', '--output-dir', str(out),
                 '--quiet', '--no-plot', '--bag', str(bag)]) == 0
    topics = read_bag(bag)
    columns = read_csv(out / 'results.csv')
    estimates = topics['/controller/parameters']
    (dimension,) = {tuple((d.label, d.size, d.stride) for d in message.layout.dim)
                    for _, message in estimates}
    names = ('r0', 'r1', 's0', 's1', 't0')
    assert dimension == ((','.join(names), len(names), len(names)),)
    stamps = np.array([stamp for stamp, _ in estimates]) / 1e9
    assert np.array_equal(stamps, columns['time'])
    values = np.array([list(message.data) for _, message in estimates])
    for index, name in enumerate(names):
        assert np.array_equal(values[:, index], columns[name]), name
    assert len(topics['/controller/prediction_error']) == len(columns['time'])


def test_record_writes_a_self_tuners_estimate_with_its_layout(ros, tmp_path, processes):
    # (in the root namespace: the file's sections name the nodes as /controller ...)
    config = str(Path(__file__).parents[1] / 'config' / 'astrom_wittenmark_3_7.yaml')
    processes += [start_node(name, '--params-file', config,
                             '-p', 'rate_hz:=20.0', '-p', 'input_timeout:=1.0')
                  for name in ('reference_generator', 'reference_model', 'plant', 'controller')]
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen([str(Path(sys.executable).parent / 'record'), str(bag)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(recorder)
    wanted = {'record: recording /controller/parameters',
              'record: recording /controller/prediction_error'}
    announced: set[str] = set()

    def all_announced(line: str) -> bool:
        announced.add(line)
        return wanted <= announced
    read_until(recorder.stdout, all_announced, timeout=60.0)
    assert stop([recorder]) == [0]
    topics = read_bag(bag)
    estimates = topics['/controller/parameters']
    for _, message in estimates:
        (dimension,) = message.layout.dim
        assert dimension.label == 'r0,r1,s0,s1,t0'
        assert len(message.data) == dimension.size == 5
