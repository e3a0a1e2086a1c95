"""PD baseline: the law, its gravity feed-forward, its parameter files."""

import numpy as np
import pytest

from flexjoint_mj import dynamics
from flexjoint_mj.baselines import PDController, PDGains, gravity_voltage
from flexjoint_mj.params import PAPER_PLANT


def _equilibrium_state(q, params=PAPER_PLANT):
    """Rest state holding the links at q against gravity (closed form)."""
    q = np.asarray(q, dtype=float)
    g = dynamics.gravity_vector(q, params)
    K, r, Km = (np.asarray(v) for v in (params.K, params.r, params.Km))
    qm = (q + g / K) / r  # K (r qm - q) = g(q)
    current = r * g / Km  # r K (r qm - q) = Km I
    return np.concatenate([q, qm, np.zeros(4), current])


@pytest.mark.parametrize("q", [(0.0, 0.0), (1.0, 1.0), (-0.4, 2.0)])
def test_gravity_voltage_holds_the_arm_at_rest(q):
    x = _equilibrium_state(q)
    u = gravity_voltage(np.asarray(q))
    derivative = dynamics.state_derivative(x, u)
    # Every rate vanishes to rounding: the largest terms are K*r*qm ~ 500 N·m and
    # L*di/dt terms ~ 1e3 A/s scale, so 1e-9 is many orders below any real motion.
    np.testing.assert_allclose(derivative, 0.0, atol=1e-9)


def test_gravity_voltage_closed_form_horizontal_arm():
    # At q = 0 both links are horizontal: g1 = (m1 lc1 + m2 l1 + m2 lc2) g,
    # g2 = m2 lc2 g; u = R r g / Km.
    g1 = (1.0 * 0.5 + 2.0 * 1.0 + 2.0 * 0.5) * 9.81
    g2 = 2.0 * 0.5 * 9.81
    expected = 1.6 * 0.02 / 0.26 * np.array([g1, g2])
    # 1e-12 relative: the same arithmetic in another order.
    np.testing.assert_allclose(gravity_voltage([0.0, 0.0]), expected, rtol=1e-12)


def test_pd_law_by_hand_and_saturation():
    pd = PDController((PDGains(20.0, 2.0), PDGains(10.0, 1.0)))
    u = pd([1.0, 0.5], [0.0, 0.1], [0.5, 0.5], [0.2, 0.0])
    # Exact: small integers and halves.
    np.testing.assert_array_equal(u, [20.0 * 0.5 + 2.0 * -0.2, 10.0 * 0.0 + 1.0 * 0.1])
    saturated = pd([10.0, -10.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(saturated, [40.0, -40.0])


def test_pd_batched_equals_scalar():
    rng = np.random.default_rng(3)
    pd = PDController((PDGains(15.0, 1.5), PDGains(8.0, 0.7)), gravity_compensation=True)
    args = [rng.normal(size=(7, 2)) for _ in range(4)]
    batched = pd(*args)
    one_by_one = np.stack([pd(*(a[i] for a in args)) for i in range(7)])
    np.testing.assert_array_equal(batched, one_by_one)


def test_vector_and_dict_round_trip():
    pd = PDController.from_vector([30.0, 3.0, 12.0, 0.5], gravity_compensation=True)
    np.testing.assert_array_equal(pd.to_vector(), [30.0, 3.0, 12.0, 0.5])
    assert PDController.from_dict(pd.to_dict()) == pd
    assert pd.to_dict()["controller"] == "pd"


@pytest.mark.parametrize(
    "data, message",
    [
        ({"controller": "t1", "joints": []}, "expected 'pd'"),
        ({"controller": "pd", "joints": [{"kp": 1.0, "kd": 1.0}]}, "list of two"),
        ({"controller": "pd", "joints": [{"kp": 1.0}, {"kp": 1.0, "kd": 1.0}]}, r"joints\[0\]"),
        ({"controller": "pd", "joints": [{"kp": 1.0, "kd": 1.0}, {"kp": -1.0, "kd": 1.0}]},
         r"joints\[1\]\.kp = -1\.0"),
        ({"controller": "pd", "joints": [{"kp": 1.0, "kd": "x"}, {"kp": 1.0, "kd": 1.0}]},
         r"joints\[0\]\.kd"),
        ({"controller": "pd", "gravity_compensation": "yes",
          "joints": [{"kp": 1.0, "kd": 1.0}] * 2}, "gravity_compensation"),
        ({"controller": "pd", "gains": 1, "joints": [{"kp": 1.0, "kd": 1.0}] * 2}, "unknown key"),
        ([1, 2], "JSON object"),
    ],
)
def test_bad_parameter_data_refused(data, message):
    with pytest.raises(ValueError, match=message):
        PDController.from_dict(data)


@pytest.mark.parametrize("vector", [[1.0, 2.0, 3.0], [1.0, np.nan, 1.0, 1.0]])
def test_bad_vectors_refused(vector):
    with pytest.raises(ValueError):
        PDController.from_vector(vector)
