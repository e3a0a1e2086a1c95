"""Pulse disturbance and transport delay against their definitions."""

import math

import numpy as np
import pytest

from flexjoint_mj.signals import (
    DelayLine,
    Disturbance,
    as_finite,
    disturbance_samples,
    pulse_train,
    sampled_pair,
    whole_periods,
)

CONTROL_PERIOD = 1e-3  # s, the scenarios' control period


def _pulse_by_definition(t, amplitude, period, delay, width):
    """Brute force: walk the pulses one by one and test the half-open interval."""
    for k in range(int(t // period) + 2):
        start = delay + k * period
        if start <= t < start + width * period:
            return amplitude
    return 0.0


# Table 5's amplitudes, and a negative one.
@pytest.mark.parametrize("amplitude", [1.0, 2.0, 4.0, -3.0])
@pytest.mark.parametrize(
    "period, delay, width",
    [(2.0, 0.7, 0.3), (1.0, 0.0, 0.5), (0.5, 0.25, 0.1)],
)
def test_pulse_train_matches_definition_on_an_irregular_grid(amplitude, period, delay, width):
    # Random times avoid the edges (where only the snapping convention decides),
    # so the brute-force interval test is the exact reference.
    times = np.random.default_rng(7).uniform(0.0, 10.0, 2000)
    expected = [_pulse_by_definition(t, amplitude, period, delay, width) for t in times]
    # Exact equality: the signal is either the amplitude or zero.
    np.testing.assert_array_equal(pulse_train(times, amplitude, period, delay, width), expected)


def test_paper_pulse_times_and_widths_at_the_control_rate():
    t = np.arange(10001) * CONTROL_PERIOD
    pulse = pulse_train(t, 2.0)
    on = np.flatnonzero(pulse)
    rises = on[np.flatnonzero(np.diff(on, prepend=-2) > 1)]
    falls = on[np.flatnonzero(np.diff(on, append=on[-1] + 2) > 1)] + 1
    # Sample indices of [0.7 + 2k, 1.3 + 2k) s at 1 kHz: rising edge in, falling edge out.
    assert rises.tolist() == [700, 2700, 4700, 6700, 8700]
    assert falls.tolist() == [1300, 3300, 5300, 7300, 9300]
    # 30 % of 2 s = 0.6 s = 600 samples per pulse, exactly.
    assert (falls - rises).tolist() == [600] * 5
    assert set(pulse.tolist()) == {0.0, 2.0}


def test_edge_samples_follow_the_half_open_convention():
    # 700 * 1e-3 is 0.7000000000000001 and 1300 * 1e-3 rounds the other way on the
    # phase; both nominal edges must still be "on at the start, off at the end".
    assert pulse_train(0.7, 1.0) == 1.0
    assert pulse_train(700 * CONTROL_PERIOD, 1.0) == 1.0
    assert pulse_train(1.3, 1.0) == 0.0
    # Edges are snapped within 1e-9 of a period (2e-9 s here); a time 1e-8 s inside
    # or outside a pulse is decided by the interval itself.
    assert pulse_train(1.3 - 1e-8, 1.0) == 1.0
    assert pulse_train(0.7 - 1e-8, 1.0) == 0.0
    assert pulse_train(0.7 + 1e-8, 1.0) == 1.0


def test_pulse_train_keeps_leading_axes():
    t = np.arange(24.0).reshape(2, 3, 4) * 0.25
    flat = pulse_train(t.ravel(), 1.5)
    out = pulse_train(t, 1.5)
    assert out.shape == (2, 3, 4)
    # Exact: the batched call is the same elementwise computation.
    np.testing.assert_array_equal(out.ravel(), flat)


def test_disturbance_voltage_is_the_same_pulse_on_both_motors():
    t = np.linspace(0.0, 10.0, 4001)
    d = Disturbance(4.0)
    v = d.voltage(t)
    assert v.shape == (4001, 2)
    # Exact equality: the same expression for both motors.
    np.testing.assert_array_equal(v[:, 0], pulse_train(t, 4.0))
    np.testing.assert_array_equal(v[:, 1], v[:, 0])
    assert d.to_dict() == {"amplitude_v": 4.0, "period_s": 2.0, "delay_s": 0.7,
                           "width_fraction": 0.3}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"amplitude_v": math.nan}, "amplitude_v"),
        ({"amplitude_v": 1.0, "period_s": 0.0}, "period_s"),
        ({"amplitude_v": 1.0, "delay_s": -0.1}, "delay_s"),
        ({"amplitude_v": 1.0, "width_fraction": 1.5}, "width_fraction"),
        ({"amplitude_v": "a lot"}, "amplitude_v"),
    ],
)
def test_bad_disturbance_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Disturbance(**kwargs)


def test_pulse_train_refuses_non_finite_times():
    with pytest.raises(ValueError, match="finite"):
        pulse_train([0.0, math.inf], 1.0)


@pytest.mark.parametrize("delay_s, steps", [(0.0, 0), (1e-3, 1), (0.2, 200), (0.3, 300)])
def test_delay_line_returns_the_sample_of_n_steps_earlier(delay_s, steps):
    rng = np.random.default_rng(3)
    initial = rng.normal(size=4)
    samples = rng.normal(size=(1000, 4))
    line = DelayLine(delay_s, CONTROL_PERIOD, initial)
    assert line.steps == steps
    out = np.array([line.push(s) for s in samples])
    # Exact equality: the line only stores and returns copies.
    for k in range(len(samples)):
        expected = samples[k - steps] if k >= steps else initial
        np.testing.assert_array_equal(out[k], expected)


def test_delay_line_copies_what_it_is_given():
    sample = np.ones(4)
    line = DelayLine(2e-3, CONTROL_PERIOD, np.zeros(4))
    line.push(sample)
    sample[:] = 7.0  # mutating the caller's array must not reach the stored sample
    line.push(sample)
    np.testing.assert_array_equal(line.push(sample), np.ones(4))
    zero_delay = DelayLine(0.0, CONTROL_PERIOD, np.zeros(4))
    returned = zero_delay.push(sample)
    sample[:] = 9.0
    np.testing.assert_array_equal(returned, np.full(4, 7.0))


def test_delay_line_handles_batched_samples():
    line = DelayLine(3e-3, CONTROL_PERIOD, np.zeros((5, 4)))
    samples = np.arange(10 * 5 * 4, dtype=float).reshape(10, 5, 4)
    out = np.array([line.push(s) for s in samples])
    np.testing.assert_array_equal(out[3:], samples[:-3])
    np.testing.assert_array_equal(out[:3], 0.0)


@pytest.mark.parametrize("delay_s", [0.25e-3, 0.2005, -1e-3, math.nan])
def test_delay_must_be_whole_periods_and_non_negative(delay_s):
    with pytest.raises(ValueError, match="delay_s"):
        DelayLine(delay_s, CONTROL_PERIOD, np.zeros(4))


def test_whole_periods_absorbs_decimal_rounding_only():
    # 0.3 / 1e-3 is 299.99999999999994 in floating point: still 300 periods.
    assert whole_periods("delay_s", 0.3, 1e-3) == 300
    assert whole_periods("duration_s", 10.0, 1e-3) == 10000
    # One part in 1e7 is far beyond rounding: refused.
    with pytest.raises(ValueError, match="whole number"):
        whole_periods("duration_s", 10.0 * (1 + 1e-7), 1e-3)
    with pytest.raises(ValueError, match="control_period_s"):
        whole_periods("delay_s", 0.1, 0.0)


def test_disturbance_samples_and_sampled_pair():
    t = np.arange(3001) * CONTROL_PERIOD
    assert disturbance_samples(None, t) is None
    samples = disturbance_samples(Disturbance(1.0), t)
    # Exact: the same pulse expression at the same times.
    np.testing.assert_array_equal(samples, Disturbance(1.0).voltage(t))
    with pytest.raises(ValueError, match="Disturbance"):
        disturbance_samples(2.0, t)  # an amplitude is not a disturbance

    class Broken:
        def voltage(self, t):
            return np.full(np.shape(t) + (2,), np.nan)

    with pytest.raises(ValueError, match="not finite"):
        disturbance_samples(Broken(), t)
    with pytest.raises(ValueError, match=r"expected \(4, 2\)"):
        sampled_pair("q_ref", np.zeros((4, 3)), 4)


@pytest.mark.parametrize("value", [math.nan, -math.inf, "x", None])
def test_as_finite_names_the_value(value):
    with pytest.raises(ValueError, match="amplitude"):
        as_finite("amplitude", value)
