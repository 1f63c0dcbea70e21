"""
The self-tuner's gain store: a controller process killed mid-run resumes its estimate and P.

A real controller process runs Example 3.7 (config/astrom_wittenmark_3_7.yaml) in lockstep
with ``trigger: input``; the test plays the lockstep clock, the command and the plant (the DC
motor sampled by scipy's zero-order hold, a plain state recursion here). It is killed with
SIGKILL once its store holds the estimate of its last tick, and restarted with the same
store (its simulated time starts again at 0, a lockstep run of its own; the plant goes on
where it was). The oracles: a plain recursive least squares written here, on the signals
filtered by scipy (``1/A_m*``, from rest), from the initial values for the first run and
from what the store holds for the second; the estimates the killed controller published;
the RST law ``R u = T u_c - S y`` written here.
"""

import json
import math
from pathlib import Path
import signal

from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.nodes.gain_store import (
    EstimateSettings, GainSettings, GainStoreError, load_gains, save_estimate, save_gains)
from direct_str_ros.tools.processes import read_until
from helpers import LockstepController, observer_form, refill_oracle, RosSession, spin_until
import numpy as np
import pytest
import scipy.signal

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'astrom_wittenmark_3_7.yaml'
H = 0.5
A_M = np.array([1.0, -1.3205, 0.4966])  # the configuration's model_denominator_q
SETTINGS = EstimateSettings(1, 2, 1, (-1.3205, 0.4966), (), '', H)  # rate_hz 2


def square(k):
    """Return Example 3.7's command at tick ``k``: amplitude 1, period 50 s, +1 first."""
    return 1.0 if (k * H) % 50.0 < 25.0 else -1.0


class Motor:
    """The DC motor 1/(s(s + 1)) sampled with a zero-order hold at H (scipy's c2d)."""

    def __init__(self):
        a, b, c, d = observer_form([0.0, 1.0], [1.0, 0.0])
        self.a, self.b, self.c, _, _ = scipy.signal.cont2discrete((a, b, c, d), H, 'zoh')
        self.x = np.zeros((2, 1))

    def step(self, u):
        """Apply ``u`` over one period; return the output at its end."""
        self.x = self.a @ self.x + self.b * u
        return float((self.c @ self.x)[0, 0])


def run(ros, processes, store):
    """Start a controller process on the configuration and ``store``, in lockstep."""
    return LockstepController(
        ros, processes, int(H * 1e9),
        ('--params-file', str(CONFIG), '-p', f'gain_store:={store}',
         '-p', 'gain_store_period:=0.05'), arrays=('controller/parameters',))


def plain_rls(theta, p, controls, outputs, first, floor=1e-3):
    """
    Return ``theta`` and ``P`` after each tick: RLS from ``first`` on, on signals from rest.

    ``u_f = u/A_m*``, ``y_f = y/A_m*`` from zero initial state (scipy), ``phi(k) = [u_f(k-1),
    u_f(k-2), y_f(k-1), y_f(k-2)]``, the textbook update with ``lambda = 1``, and ``r0`` kept
    at least ``floor`` (leading_coefficient_min, sign_b = 1).
    """
    u_f = scipy.signal.lfilter([1.0], A_M, controls)
    y_f = scipy.signal.lfilter([1.0], A_M, outputs)
    history = []
    for k, y in enumerate(outputs):
        if k >= first:
            phi = np.array([u_f[k - 1] if k >= 1 else 0.0, u_f[k - 2] if k >= 2 else 0.0,
                            y_f[k - 1] if k >= 1 else 0.0, y_f[k - 2] if k >= 2 else 0.0])
            gain = p @ phi / (1.0 + phi @ p @ phi)
            theta = theta + gain * (y - phi @ theta)
            p = p - np.outer(gain, phi @ p)
            theta[0] = max(theta[0], floor)
        history.append((theta.copy(), p.copy()))
    return history


def rst(theta, y, y_prev, u_prev, u_c):
    """Return ``u`` from ``r0 u + r1 u(t-1) = t0 u_c - s0 y - s1 y(t-1)``, ``t0 = A_m(1)``."""
    r0, r1, s0, s1 = theta
    return (A_M.sum() * u_c - s0 * y - s1 * y_prev - r1 * u_prev) / r0


def stored(store):
    """Return the estimate and the covariance the store file holds (read as JSON here)."""
    document = json.loads(store.read_text())
    assert document['law'] == 'direct_str'
    return np.array(document['parameters']), np.array(document['covariance'])


@pytest.mark.slow
def test_a_killed_self_tuner_resumes_its_estimate_and_covariance(processes, tmp_path):
    store = tmp_path / 'estimate.json'
    motor, u = Motor(), 0.0
    # the first run's driver in a session of its own, closed before the restart: its
    # transient-local publishers must not hand the new process samples of the first run
    session = RosSession()
    try:
        first = run(session, processes, store)
        ys, us = [], []
        for k in range(1, 61):  # 30 s: the first step and the estimate well under way
            y = motor.step(u)
            u = first.step(square(k), y)
            ys.append(y)
            us.append(u)
        last = first.arrays['controller/parameters'][-1][:4]
        # the clock stands still: wait for a periodic save of the last tick's estimate
        spin_until(first.executor, lambda: store.exists() and
                   list(stored(store)[0]) == last, what='a save of the last estimate')
        first.process.send_signal(signal.SIGKILL)
        first.process.wait(timeout=10)
    finally:
        session.close()
    theta, p = stored(store)
    oracle = plain_rls(np.array([1.0, 0.0, 0.0, 0.0]), 100.0 * np.eye(4), us, ys, 0)
    np.testing.assert_allclose(theta, oracle[-1][0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p, oracle[-1][1], rtol=1e-9, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(p) > 0.0) and np.trace(p) < 100.0  # it learned
    np.testing.assert_array_equal(load_gains(store, SETTINGS)[1], p)

    # and the second in a session made after the kill: a participant that knew the killed
    # process keeps its endpoints until their lease ends, and would count them as matches
    session = RosSession()
    try:
        resumed_run(session, processes, store, motor, u, theta, p)
    finally:
        session.close()


def resumed_run(ros, processes, store, motor, u, theta, p):
    """Restart the controller on ``store``; check it resumes ``theta`` and ``P`` and learns on."""
    second = run(ros, processes, store)
    lines = read_until(second.process.stdout, lambda line: 'resumed' in line, timeout=60.0)
    assert 'resumed the estimate r0 = ' in lines[-1] and str(store) in lines[-1]
    ys2, us2 = [], []
    for k in range(61, 121):
        y = motor.step(u)
        u = second.step(square(k), y)
        ys2.append(y)
        us2.append(u)
    # the signal history re-filled until the filter's memory of its start is below 1e-6 (41
    # ticks), the estimate held; the first keeps the control held (safe_control 0); then the
    # RLS from the stored theta and P
    refill = refill_oracle(DirectStrConfig(str_order=2, str_delay=1,
                                           model_denominator_q=tuple(A_M[1:])))
    assert us2[0] == 0.0 and refill == 41
    estimates = np.array(second.arrays['controller/parameters'])[:, :4]
    np.testing.assert_array_equal(estimates[:refill], [theta] * refill)
    resumed = plain_rls(theta, p, us2, ys2, refill)
    np.testing.assert_allclose(estimates, [t for t, _ in resumed], rtol=1e-6, atol=1e-12)
    assert not np.allclose(estimates[-1], theta)  # it learned on
    for k in range(1, len(us2)):
        assert us2[k] == pytest.approx(rst(estimates[k], ys2[k], ys2[k - 1], us2[k - 1],
                                           square(61 + k)), rel=1e-9, abs=1e-12)
    # a fresh start (P = 100 I) from the same estimate would not have done the same
    fresh = plain_rls(theta, 100.0 * np.eye(4), us2, ys2, refill)
    assert not np.allclose(fresh[-1][0], estimates[-1], rtol=1e-6, atol=0.0)
    assert math.isfinite(second.arrays['controller/parameters'][-1][4])


def test_a_store_of_another_law_or_structure_or_shape_is_refused_with_the_reason(tmp_path):
    path = tmp_path / 'estimate.json'
    theta, p = np.array([0.1, 0.08, 0.3, -0.1]), np.diag([1.0, 2.0, 3.0, 4.0])
    save_estimate(path, theta, p, SETTINGS)
    back = load_gains(path, SETTINGS)
    assert np.array_equal(back[0], theta) and np.array_equal(back[1], p)
    for settings, words in [
            (EstimateSettings(1, 3, 1, (-1.3205, 0.4966, 0.0), (), '', H), 'other settings'),
            (EstimateSettings(1, 2, 2, (-1.3205, 0.4966), (0.2,), '', H), 'other settings'),
            (EstimateSettings(1, 2, 1, (-1.3, 0.4966), (), '', H), 'other settings'),
            (EstimateSettings(-1, 2, 1, (-1.3205, 0.4966), (), '', H), 'other settings'),
            (EstimateSettings(1, 2, 1, (-1.3205, 0.4966), (), 'other key', H), 'other settings'),
            # the same model learned at another sample period is another model
            (EstimateSettings(1, 2, 1, (-1.3205, 0.4966), (), '', 0.1), 'other settings')]:
        with pytest.raises(GainStoreError, match=words):
            load_gains(path, settings)
    # a store of the lesson's law, read by a self-tuner, and the reverse
    save_gains(tmp_path / 'gains.json', 0.5, 0.5, GainSettings(1, 1.5, 1.5, ''))
    with pytest.raises(GainStoreError, match="what law 'mrac' learned; this controller runs "
                                             "law 'direct_str'"):
        load_gains(tmp_path / 'gains.json', SETTINGS)
    with pytest.raises(GainStoreError, match="what law 'direct_str' learned"):
        load_gains(path, GainSettings(1, 1.5, 1.5, ''))
    document = json.loads(path.read_text())
    for change, words in [
            ({'parameters': [0.1, 0.2, 0.3]}, 'must be 4 finite numbers'),
            ({'parameters': [0.1, 0.2, 0.3, 'x']}, 'must be 4 finite numbers'),
            ({'covariance': np.eye(3).tolist()}, '4 x 4'),
            ({'covariance': (np.eye(4) + np.triu(np.ones((4, 4)), 1)).tolist()},
             'not symmetric'),
            ({'covariance': (-np.eye(4)).tolist()}, 'not positive definite')]:
        path.write_text(json.dumps({**document, **change}))
        with pytest.raises(GainStoreError, match=words):
            load_gains(path, SETTINGS)
    path.write_text(json.dumps(document).replace('0.1', 'Infinity', 1))
    with pytest.raises(GainStoreError, match='must be 4 finite numbers'):
        load_gains(path, SETTINGS)
