"""
Faults of issue 13 in the plant, each reproduced, then fixed.

2. The actuator's exact step was wrong for fast actuators (scaling and squaring of a badly
   scaled matrix made the plant an integrator at 1e8 rad/s).
3. Changing ``measurement_delay`` at runtime published measurements the plant never made
   (the delay line was rebuilt full of ``initial_output``).
"""

from decimal import Decimal, localcontext
import itertools
import math

from direct_str_ros.core.plant import Plant, PlantConfig, zoh_matrices
from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.sampled_loop import Scenario, simulate
from helpers import advance_clock, Driver, sim_params, spin_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from scipy.signal import cont2discrete

# -- 2. The actuator's exact step ----------------------------------------------------------


def decimal_expm(matrix, digits=60):
    """
    Return ``expm(matrix)`` computed with ``digits`` significant digits (an oracle).

    Scaling and squaring with a Taylor series, in Python's decimal arithmetic: the badly
    scaled matrices that defeat it in double precision lose nothing that shows at 60 digits.

    :param matrix: a square matrix of Decimal numbers
    :param digits: the working precision
    :return: the exponential, as a matrix of Decimal numbers
    """
    n = len(matrix)
    with localcontext() as context:
        context.prec = digits
        norm = max(sum(abs(x) for x in row) for row in matrix)
        squarings = 0
        while norm > Decimal('0.5'):
            norm /= 2
            squarings += 1
        scale = Decimal(2) ** -squarings
        m = [[x * scale for x in row] for row in matrix]
        result = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        term = [row[:] for row in result]
        for order in range(1, 60):
            term = [[sum(term[i][k] * m[k][j] for k in range(n)) / order for j in range(n)]
                    for i in range(n)]
            result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
        for _ in range(squarings):
            result = [[sum(result[i][k] * result[k][j] for k in range(n)) for j in range(n)]
                      for i in range(n)]
        return result


def oracle_step(a, b, wn, zeta, h):
    """
    Return ``[Phi | Gamma]`` of the plant with its actuator in balanced coordinates.

    The state is ``[y, p, v/wn]`` (the actuator's velocity over its natural frequency), in
    which every entry of the step is of order one; built from the equations, independently
    of the package.
    """
    a, b, wn, zeta, h = (Decimal(x) for x in (a, b, wn, zeta, h))
    with localcontext() as context:
        context.prec = 60
        tau = wn * h
        augmented = [[a * h, b * h, 0, 0], [0, 0, tau, 0], [0, -tau, -2 * zeta * tau, tau],
                     [0, 0, 0, 0]]
        augmented = [[Decimal(x) for x in row] for row in augmented]
        exponential = decimal_expm(augmented)
    return np.array([[float(x) for x in row] for row in exponential[:3]])


def balanced(step, wn):
    """Return a step ``[Phi | Gamma]`` of the state ``[y, p, v]`` for ``[y, p, v/wn]``."""
    step = np.array(step, dtype=float)
    step[:, 2] *= wn
    step[2, :] /= wn
    return step


def assert_exact(step, oracle, rtol):
    """
    Assert that ``step`` equals ``oracle`` to ``rtol``, row by row and as a whole.

    The output's and the actuator position's rows each to ``rtol`` of their largest entry
    (what the step adds to ``y`` and ``p``), the matrix to ``rtol`` of its largest entry (the
    velocity's row decays to nothing for a fast actuator).
    """
    error = np.abs(step - oracle)
    for row in (0, 1):
        assert error[row].max() <= rtol * np.abs(oracle[row]).max(), (row, step, oracle)
    assert error.max() <= rtol * np.abs(oracle).max(), (step, oracle)


def test_2_the_step_of_a_fast_actuator_keeps_the_plants_pole():
    # the example: Phi_yy was 1, the plant an integrator
    a, b, wn, h = -0.6, 1.2, 1e8, 0.01
    step = zoh_matrices(a, b, wn, 1.0, h)
    assert step[0, 0] == pytest.approx(math.exp(a * h), rel=1e-15)
    # critically damped: p = u*(1 - exp(-wn*t)*(1 + wn*t)), settled long before h
    lag = math.exp(a * h) * (2 * wn + a) / (wn + a) ** 2
    assert step[0, 3] == pytest.approx(b * (math.expm1(a * h) / a - lag), rel=1e-14)


NATURAL_FREQUENCIES = (0.1, 1.0, 15.13, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e10, 1e12)
DAMPINGS = (0.05, 0.5, 0.99124, 1.0, 1.5, 7.0, 1e3, 1e6)
PLANTS = ((-0.6, 1.2, 0.002), (-1.0, 0.8, 0.01), (0.5, -2.0, 0.1), (-15.13, 2.0, 0.002))


@pytest.mark.parametrize('wn', NATURAL_FREQUENCIES)
def test_2_the_step_equals_a_60_digit_matrix_exponential(wn):
    for zeta, (a, b, h) in itertools.product(DAMPINGS, PLANTS):
        assert_exact(balanced(zoh_matrices(a, b, wn, zeta, h), wn),
                     oracle_step(a, b, wn, zeta, h), 1e-12)


def test_2_the_step_equals_a_60_digit_matrix_exponential_at_resonances_and_long_steps():
    # the plant's pole on one of the actuator's, nearly double poles, steps of 100 s
    for wn, zeta in itertools.product((1.0, 15.13, 1e3), (1.0, 1.5, 7.0)):
        q = math.sqrt(zeta * zeta - 1.0)
        for a, h in itertools.product((-wn, -wn * (zeta + q), -wn / (zeta + q)),
                                      (0.002, 0.1, 1.0)):
            assert_exact(balanced(zoh_matrices(a, 2.0, wn, zeta, h), wn),
                         oracle_step(a, 2.0, wn, zeta, h), 1e-12)
    for wn, zeta in itertools.product((0.1, 15.13, 1e5), (0.001, 0.999999, 1.000001, 1e6)):
        assert_exact(balanced(zoh_matrices(-0.6, 1.2, wn, zeta, 100.0), wn),
                     oracle_step(-0.6, 1.2, wn, zeta, 100.0), 1e-12)


@pytest.mark.parametrize('wn, zeta', list(itertools.product(
    (0.1, 1.0, 15.13, 1e2, 1e3, 1e4), (0.05, 0.99124, 1.0, 2.0))))
def test_2_the_step_equals_scipys_cont2discrete_of_the_series_plant_and_actuator(wn, zeta):
    # scipy's matrix exponential is itself exact to 1e-12 up to about 1e4 rad/s here
    a, b, h = -0.6, 1.2, 0.002
    plant = (np.array([[a]]), np.array([[b]]), np.array([[1.0]]), np.array([[0.0]]))
    actuator = (np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]]),
                np.array([[0.0], [wn * wn]]), np.array([[1.0, 0.0]]), np.array([[0.0]]))
    # the series connection: the actuator's output p drives the plant; state [y, p, v]
    series_a = np.block([[plant[0], plant[1] @ actuator[2]],
                         [np.zeros((2, 1)), actuator[0]]])
    series_b = np.vstack([plant[1] @ actuator[3], actuator[1]])
    phi, gamma, *_ = cont2discrete((series_a, series_b, np.eye(3), np.zeros((3, 1))), h)
    assert_exact(balanced(zoh_matrices(a, b, wn, zeta, h), wn),
                 balanced(np.hstack([phi, gamma]), wn), 1e-12)


def lesson_with_actuator(wn):
    """Return the lesson's study with an actuator of natural frequency ``wn`` (0: none)."""
    return Scenario(plant=PlantConfig(actuator_natural_frequency=wn))


@pytest.mark.parametrize('wn', (1e7, 1e8, 1e12))
def test_2_a_very_fast_actuator_is_no_actuator(wn):
    # the sweep: RMS 0.0241 to 0.0376 from 1e7 rad/s on, where 0.0181 is right
    plain, fast = simulate(lesson_with_actuator(0.0)), simulate(lesson_with_actuator(wn))
    assert rms_after(fast['time'], fast['tracking_error'], 25.0) == pytest.approx(
        rms_after(plain['time'], plain['tracking_error'], 25.0), rel=1e-5)
    for name in ('plant_output', 'control', 'gain_y', 'gain_r'):
        np.testing.assert_allclose(fast[name], plain[name], rtol=0, atol=1e-5, err_msg=name)


@pytest.mark.skipif(not compiled_loop.available(), reason='numba is not installed')
def test_2_the_compiled_loop_takes_the_same_steps_with_a_fast_actuator():
    scenario = lesson_with_actuator(1e8)
    expected, compiled = simulate(scenario), compiled_loop.simulate_compiled(scenario)
    for name in expected:
        assert np.array_equal(compiled[name], expected[name]), name


# -- 3. A runtime change of measurement_delay keeps the channel's history ------------------

def test_3_a_new_delay_publishes_the_true_past_measurements():
    config = PlantConfig(initial_output=-1.0)
    plant = Plant(config)
    published = [plant.channel(float(k), k) for k in range(1, 11)]  # no delay: 1 to 10
    plant.reconfigure(PlantConfig(initial_output=-1.0, measurement_delay=4))
    published += [plant.channel(float(k), k) for k in range(11, 15)]
    assert published[10:] == [7.0, 8.0, 9.0, 10.0]  # was [-1.0] * 4: never measured
    plant.reconfigure(PlantConfig(initial_output=-1.0, measurement_delay=1))
    assert [plant.channel(float(k), k) for k in range(15, 17)] == [14.0, 15.0]  # 11-13 dropped
    # longer than the run so far: before the first tick the plant's output was its initial one
    plant.reconfigure(PlantConfig(initial_output=-1.0, measurement_delay=20))
    assert [plant.channel(float(k), k) for k in (17, 18)] == [-1.0, -1.0]


def test_3_changing_the_delay_on_a_running_plant_node_publishes_only_real_measurements(ros):
    # y = 2u settles within a few ticks (a = -50, b = 100); u varies so each y is distinct
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, schedule_times=[0.0], schedule_a=[-50.0], schedule_b=[100.0])))
    driver = ros.node(Driver(ros.context, publish_to=['control'], listen_to=['plant_output']))
    executor = ros.executor(plant, driver)
    client = AsyncParameterClient(driver, 'plant')
    spin_until(executor, client.services_are_ready, what='parameter services')
    published = driver.received['plant_output']

    def tick(k):
        driver.publish('control', 1.0 + 0.1 * math.sin(0.3 * k))
        advance_clock(executor, driver, plant, k * 10_000_000)
        spin_until(executor, lambda: len(published) == k, what=f'plant_output of tick {k}')

    def set_delay(ticks):
        future = client.set_parameters([Parameter('measurement_delay', value=ticks)])
        spin_until(executor, future.done, what='set_parameters response')
        assert future.result().results[0].successful

    for k in range(1, 61):
        tick(k)
    measured = list(published)  # without a delay the published output is the plant's y
    assert 1.7 < min(measured[-10:]) and max(measured[-10:]) < 2.3  # settled near 2
    set_delay(50)  # what `ros2 param set /plant measurement_delay 50` calls
    for k in range(61, 101):
        tick(k)
    # the measurements of ticks 11 to 50, 50 ticks late (was: 40 samples of 0.0)
    assert published[60:100] == measured[10:50]
    set_delay(45)  # shorter: the measurements of ticks 51 to 55 are skipped, never invented
    for k in range(101, 106):
        tick(k)
    assert published[100:105] == measured[55:60]


@pytest.mark.parametrize('kwargs, name, rule', [
    ({'actuator_natural_frequency': 2e12}, 'actuator_natural_frequency', 'must be <= 1e+12'),
    ({'actuator_damping_ratio': 2e6}, 'actuator_damping_ratio', 'must be <= 1e+06'),
])
def test_2_an_actuator_beyond_the_range_of_the_tested_exact_step_is_refused(kwargs, name, rule):
    # wn*h*zeta would overflow far beyond it; 1e12 rad/s is already no actuator (above)
    with pytest.raises(ParameterError) as caught:
        PlantConfig(**kwargs)
    assert caught.value.name == name and rule in str(caught.value)


@pytest.mark.parametrize('kwargs, rate_hz, name', [
    ({'schedule_times': [0.0], 'schedule_a': [710.0], 'schedule_b': [1.0]}, 1.0, 'schedule_a'),
    ({'schedule_times': [0.0, 5.0], 'schedule_a': [-1.0, 1600.0], 'schedule_b': [1.0, 1.0]},
     2.0, 'schedule_a'),
    ({'schedule_times': [0.0], 'schedule_a': [710.0], 'schedule_b': [1.0],
      'actuator_natural_frequency': 15.0}, 1.0, 'schedule_a'),
    ({'order': 2, 'schedule_times': [0.0], 'schedule_numerators': [0.0, 1.0],
      'schedule_denominators': [-1000.0, 0.0]}, 1.0, 'schedule_denominators'),
])
def test_4_a_plant_whose_step_overflows_at_its_rate_is_refused(kwargs, rate_hz, name):
    # every sample was inf or NaN, taken for lost measurements: a run "bounded" throughout
    from direct_str_ros.core.plant import require_finite_step
    from direct_str_ros.offline.sampled_loop import scenario_from_parameters
    config = PlantConfig(**kwargs)
    with pytest.raises(ParameterError, match='grows beyond the largest float') as caught:
        require_finite_step(config, rate_hz)
    assert caught.value.name == name
    with pytest.raises(ParameterError, match='grows beyond the largest float'):
        scenario_from_parameters({'plant': kwargs}, 10.0, rate_hz)  # sweep's runs
    require_finite_step(config, 10 * rate_hz)  # sampled fast enough: a step of exp(71)


def test_4_the_bound_is_the_exponent_of_the_largest_float():
    from direct_str_ros.core.plant import require_finite_step
    config = PlantConfig(schedule_times=[0.0], schedule_a=[709.0], schedule_b=[1e-300])
    require_finite_step(config, 1.0)  # exp(709) = 8.2e307 < 1.8e308
    with pytest.raises(ParameterError):
        require_finite_step(PlantConfig(schedule_times=[0.0], schedule_a=[709.8],
                                        schedule_b=[1e-300]), 1.0)  # exp(709.8) > 1.8e308


def test_4_a_plant_that_diverged_beyond_a_float_reports_an_error(ros):
    # it reported OK ("simulating") while publishing inf
    from diagnostic_msgs.msg import DiagnosticStatus
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=1.0, schedule_times=[0.0], schedule_a=[700.0], schedule_b=[1.0],
        input_timeout=5.0)))
    driver = ros.node(Driver(ros.context, publish_to=['control'], listen_to=['plant_output']))
    executor = ros.executor(plant, driver)
    published, diverged = driver.received['plant_output'], []
    for k in range(1, 5):
        driver.publish('control', 1.0)
        advance_clock(executor, driver, plant, k * 1_000_000_000)
        spin_until(executor, lambda: len(published) == k, what=f'plant_output of tick {k}')
        diverged.append('diverged' in plant.faults()[0])
    # y grows by exp(700) = 1e304 a tick: beyond a float within the four ticks
    assert math.isfinite(published[0]) and not math.isfinite(published[-1])
    assert diverged == [not math.isfinite(y) for y in published]
    level, message = plant.faults()[0]['diverged']
    assert level == DiagnosticStatus.ERROR and 'the loop diverged' in message
