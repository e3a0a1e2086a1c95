"""The swarm's unit box against hand-computed vectors, round trips and invariants."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from flexjoint_mj.fuzzy.search import FuzzySearchSpace
from flexjoint_mj.search_space import Coordinate, ParameterBox, search_space

KINDS = ("t1", "it2", "pd", "lqr")

# Rounding of 10**x and log10 costs a few ulps per coordinate; 1e-12 relative
# leaves three orders of magnitude above that and still fails on any real slip.
RTOL = 1e-12


@pytest.mark.parametrize("kind, dims", [("t1", 30), ("it2", 42), ("pd", 4)])
def test_dims_bounds_and_names(kind, dims):
    space = search_space(kind)
    assert space.dims == dims
    assert np.array_equal(space.lower, np.zeros(dims))
    assert np.array_equal(space.upper, np.ones(dims))
    assert len(space.names) == dims
    assert len(set(space.names)) == dims


def _centre_of_box_t1_input():
    # centre 0, offsets (0.05 + 2) / 2, sigma the geometric mean of 0.02 and 2.
    return [-1.025, 0.2, 0.0, 0.2, 1.025, 0.2]


def test_decode_centre_of_box_by_hand_t1():
    space = search_space("t1")
    v = space.decode(np.full(30, 0.5))
    joint = _centre_of_box_t1_input() * 2 + [1.0, 1.0, 1.0]
    np.testing.assert_allclose(v, joint * 2, rtol=RTOL, atol=1e-15)


def test_decode_centre_of_box_by_hand_it2():
    space = search_space("it2")
    v = space.decode(np.full(42, 0.5))
    ratio = 0.55  # (0.1 + 1) / 2
    one_input = []
    for mean in (-1.025, 0.0, 1.025):
        one_input += [mean, ratio * 0.2, 0.2]
    joint = one_input * 2 + [1.0, 1.0, 1.0]
    np.testing.assert_allclose(v, joint * 2, rtol=RTOL, atol=1e-15)


def test_decode_corners_hit_the_ranges():
    space = search_space("pd")
    np.testing.assert_allclose(space.decode(np.zeros(4)), [0.1, 0.01, 0.1, 0.01], rtol=RTOL)
    np.testing.assert_allclose(space.decode(np.ones(4)), [1e3, 1e2, 1e3, 1e2], rtol=RTOL)
    t1 = search_space("t1")
    low = t1.decode(np.zeros(30))
    high = t1.decode(np.ones(30))
    np.testing.assert_allclose(low[12:15], [1e-3] * 3, rtol=RTOL)
    np.testing.assert_allclose(high[27:30], [1e3] * 3, rtol=RTOL)


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_every_point_decodes_to_a_valid_controller(kind, data):
    space = search_space(kind)
    z = data.draw(hnp.arrays(float, (3, space.dims),
                             elements=st.floats(0.0, 1.0, allow_nan=False)))
    v = space.decode(z)
    assert v.shape == z.shape
    assert np.all(np.isfinite(v))
    if kind in ("pd", "lqr"):  # gains and weights: positive, on log scales
        assert np.all(v > 0.0)
        return
    step = 2 if kind == "t1" else 3
    per_joint = 15 if kind == "t1" else 21
    for joint in range(2):
        for inp in range(2):
            start = joint * per_joint + inp * 3 * step
            means = v[:, start:start + 3 * step:step]
            assert np.all(np.diff(means, axis=-1) > 0.0), "N < Z < P must hold"
            widths = v[:, start:start + 3 * step]
            for s in range(3):
                sig = widths[:, s * step + 1:s * step + step]
                assert np.all(sig > 0.0)
                if kind == "it2":
                    assert np.all(sig[:, 0] <= sig[:, 1]), "sigma_lower <= sigma_upper"
        gains = v[:, joint * per_joint + per_joint - 3:joint * per_joint + per_joint]
        assert np.all((gains >= 1e-3 * (1 - RTOL)) & (gains <= 1e3 * (1 + RTOL)))


@pytest.mark.parametrize("kind", KINDS)
def test_encode_inverts_decode_batched(kind):
    space = search_space(kind)
    rng = np.random.default_rng(7)
    z = rng.uniform(size=(4, 5, space.dims))
    v = space.decode(z)
    # atol: coordinates near 0 lose their relative precision through 10**x and back.
    np.testing.assert_allclose(space.encode(v), z, rtol=RTOL, atol=1e-13)
    np.testing.assert_allclose(space.decode(space.encode(v)), v, rtol=RTOL)
    assert np.all(space.contains(v))
    # Batched equals row by row, exactly: the maps are elementwise.
    for i in range(4):
        for j in range(5):
            assert np.array_equal(space.decode(z[i, j]), v[i, j])


def test_t1_space_embeds_in_it2_space():
    """An IT2 vector with sigma_lower = sigma_upper decodes from the IT2 box (ratio 1)."""
    t1, it2 = search_space("t1"), search_space("it2")
    rng = np.random.default_rng(3)
    v1 = t1.decode(rng.uniform(size=30))
    v2 = []
    for joint in range(2):
        block = v1[15 * joint:15 * joint + 15]
        for s in range(6):
            mean, sigma = block[2 * s:2 * s + 2]
            v2 += [mean, sigma, sigma]
        v2 += list(block[12:15])
    z2 = it2.encode(np.array(v2))
    assert it2.contains(np.array(v2))
    ratio_names = [i for i, n in enumerate(it2.names) if n.endswith(".ratio")]
    np.testing.assert_allclose(z2[ratio_names], 1.0, rtol=RTOL)


def test_outside_ranges_is_reported_not_clipped():
    space = search_space("pd")
    v = np.array([1e4, 1.0, 10.0, 1.0])
    z = space.encode(v)
    assert z[0] > 1.0
    assert not space.contains(v)


@pytest.mark.parametrize("z, match", [
    (np.full(29, 0.5), "last axis"),
    (np.r_[np.full(29, 0.5), 1.5], "unit box"),
    (np.r_[np.full(29, 0.5), np.nan], "unit box"),
    (np.r_[-0.1, np.full(29, 0.5)], r"j1\.x1\.Z\.mean"),
])
def test_decode_refuses_points_outside_the_box(z, match):
    with pytest.raises(ValueError, match=match):
        search_space("t1").decode(z)


def test_encode_refuses_invalid_vectors():
    space = search_space("it2")
    good = space.decode(np.full(42, 0.3))
    unordered = good.copy()
    unordered[0], unordered[3] = unordered[3], unordered[0]  # N mean above Z mean
    with pytest.raises(ValueError, match="ordered N < Z < P"):
        space.encode(unordered)
    wide_lower = good.copy()
    wide_lower[1] = 2 * wide_lower[2]
    with pytest.raises(ValueError, match="sigma_lower"):
        space.encode(wide_lower)
    negative_gain = good.copy()
    negative_gain[20] = -1.0
    with pytest.raises(ValueError, match="scaling factors"):
        space.encode(negative_gain)
    with pytest.raises(ValueError, match="finite"):
        space.encode(np.r_[good[:-1], np.inf])


@pytest.mark.parametrize("kwargs, match", [
    ({"kind": "t3"}, "unknown fuzzy controller kind"),
    ({"kind": "t1", "gain_range": (0.0, 10.0)}, "must be > 0"),
    ({"kind": "it2", "ratio_range": (0.5, 1.5)}, "<= 1"),
    ({"kind": "t1", "sigma_range": (2.0, 1.0)}, "low < high"),
    ({"kind": "t1", "centre_range": (0.0,)}, "pair"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FuzzySearchSpace(**kwargs)


def test_unknown_kind_and_range_refused():
    with pytest.raises(ValueError, match="unknown controller kind 't3'"):
        search_space("t3")
    with pytest.raises(ValueError, match="no ki_range"):
        search_space("pd", ki_range=(1.0, 2.0))
    with pytest.raises(ValueError, match="positive lower end"):
        search_space("pd", kp_range=(0.0, 2.0))


def test_parameter_box_linear_and_log_coordinates_by_hand():
    box = ParameterBox("demo", (Coordinate("a", 1.0, 100.0), Coordinate("b", -2.0, 2.0, log=False)))
    assert box.names == ("j1.log10_a", "j1.b", "j2.log10_a", "j2.b")
    np.testing.assert_allclose(box.decode([0.5, 0.25, 1.0, 1.0]), [10.0, -1.0, 100.0, 2.0],
                               rtol=RTOL)
    v = np.array([3.0, 0.7, 42.0, -1.9])
    np.testing.assert_allclose(box.decode(box.encode(v)), v, rtol=RTOL)
    assert box.ranges() == {"a_range": [1.0, 100.0], "b_range": [-2.0, 2.0]}
    narrower = box.with_ranges(a_range=(2.0, 20.0))
    assert narrower.coordinates[0].bounds == (2.0, 20.0) and box.coordinates[0].low == 1.0


@pytest.mark.parametrize("kind, size", [("t1", 12), ("it2", 18)])
def test_section_6_condition_x1_c0_fails_beside_x1_zero_everywhere_in_the_box(kind, size):
    """Why the box imposes no stability constraint (module docstring): x1·C0 > 0
    fails just beside x1 = 0 for every sampled set of membership functions."""
    from flexjoint_mj.fuzzy.stability import it2_decomposition, t1_decomposition

    decompose = t1_decomposition if kind == "t1" else it2_decomposition
    space = search_space(kind)
    vectors = space.decode(np.random.default_rng(9).uniform(size=(60, space.dims)))
    x2 = np.linspace(-1.0, 1.0, 21)
    tiny = 1e-9  # well inside the Z set of any width in the box
    for mf in np.concatenate([vectors[:, :size], vectors[:, size + 3:2 * size + 3]]):
        c0_right = decompose(mf, tiny, x2)[2]
        c0_left = decompose(mf, -tiny, x2)[2]
        holds = np.all(tiny * c0_right > 0.0) and np.all(-tiny * c0_left > 0.0)
        assert not holds
