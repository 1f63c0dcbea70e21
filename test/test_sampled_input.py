"""An input topic's sample handling: non-finite rejection, hold, age, lockstep order."""

import math

from direct_str_ros.nodes.sampled_input import SampledInput


def test_non_finite_samples_are_counted_and_the_last_good_value_is_held():
    port = SampledInput('plant_output', lockstep=False)
    assert port.offer(1.5, now=0.1)
    assert not port.offer(math.nan, now=0.2)
    assert not port.offer(-math.inf, now=0.3)
    assert port.take() == 1.5
    assert (port.received, port.rejected) == (3, 2)
    assert port.last_rejected == -math.inf
    assert port.age(0.6) == 0.5


def test_free_running_uses_the_latest_good_sample():
    port = SampledInput('reference', lockstep=False)
    assert port.take() is None
    port.offer(1.0, 0.0)
    port.offer(2.0, 0.0)
    assert port.ready()
    assert port.take() == 2.0
    assert port.age(1.0) == 1.0


def test_lockstep_hands_out_one_sample_per_take_in_order():
    port = SampledInput('control', lockstep=True)
    assert not port.ready()
    port.offer(1.0, 0.0)
    port.offer(2.0, 0.0)
    assert port.value is None
    assert port.take() == 1.0
    assert port.take() == 2.0
    assert not port.ready()


def test_lockstep_rejected_sample_keeps_its_slot_and_the_held_value():
    port = SampledInput('control', lockstep=True)
    port.offer(1.0, 0.0)
    port.offer(math.nan, 0.0)
    port.offer(3.0, 0.0)
    assert [port.take(), port.take(), port.take()] == [1.0, 1.0, 3.0]


def test_age_is_infinite_before_the_first_good_sample():
    port = SampledInput('reference', lockstep=False)
    port.offer(math.nan, 0.0)
    assert port.age(5.0) == math.inf
