"""The numba kernels: same numbers as the numpy path, usable from njit code, no allocation."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit
from test_fuzzy_reference import random_it2_vectors, random_t1_vectors

from flexjoint_mj.fuzzy import (
    PAPER_RULES,
    TYPE_REDUCERS,
    FuzzyController,
    RuleBase,
    compiled,
    it2_interval,
    it2_output,
    t1_output,
)

ANTECEDENTS = PAPER_RULES.antecedent_array
CONSEQUENTS = PAPER_RULES.consequent_array


def _cases(seed, n=200):
    rng = np.random.default_rng(seed)
    vectors = np.concatenate((random_it2_vectors(rng, n), random_it2_vectors(rng, n, narrow=True)))
    x1, x2 = rng.uniform(-1.3, 1.3, (2, 2 * n))
    return vectors, x1, x2


@pytest.mark.parametrize("method", TYPE_REDUCERS)
def test_it2_kernels_equal_numpy(method):
    vectors, x1, x2 = _cases(0)
    code = compiled.method_code(method)
    work = compiled.work_buffer(len(PAPER_RULES))
    out = np.empty(len(x1))
    compiled.it2_eval_many(vectors, x1, x2, ANTECEDENTS, CONSEQUENTS, code, work, out)
    # Same operations in a different summation order: rounding of terms <= 160.
    np.testing.assert_allclose(out, it2_output(vectors, x1, x2, type_reduction=method),
                               rtol=0, atol=1e-12)
    parallel = np.empty(len(x1))
    compiled.it2_eval_many_parallel(vectors, x1, x2, ANTECEDENTS, CONSEQUENTS, code, parallel)
    assert parallel.tolist() == out.tolist()  # the same kernel on other threads: exact
    if method != "nie-tan":
        left, right = np.empty(len(x1)), np.empty(len(x1))
        compiled.it2_interval_eval_many(vectors, x1, x2, ANTECEDENTS, CONSEQUENTS, code,
                                        work, left, right)
        yl, yr = it2_interval(vectors, x1, x2, type_reduction=method)
        np.testing.assert_allclose(left, yl, rtol=0, atol=1e-12)  # as above
        np.testing.assert_allclose(right, yr, rtol=0, atol=1e-12)


def test_relative_firing_skips_the_exponential_only_where_it_gives_zero():
    # The kernels return zero without exp() below _LOG_TINY; the rule they replace (and
    # the numpy path's) is exp() and zero below FIRING_TINY. Across the underflow band,
    # at its edges and at the extremes the two must agree to the bit. The reference is
    # libm's exp, the kernels' own (numpy's vectorised exp differs from it by an ulp in
    # places, hence the scalar loop).
    import math

    from flexjoint_mj.fuzzy.inference import FIRING_TINY

    logs = np.concatenate((np.linspace(-712.0, -705.0, 70_001), [-np.inf, -1e300, -745.2,
                           -709.0, np.log(FIRING_TINY), np.nextafter(np.log(FIRING_TINY), 0.0),
                           compiled._LOG_TINY, -1.0, 0.0]))
    expected = np.array([math.exp(value) for value in logs])
    expected *= expected >= FIRING_TINY
    got = np.array([compiled._relative(value) for value in logs])
    assert got.tobytes() == expected.tobytes()
    assert (got[logs < compiled._LOG_TINY] == 0.0).all()
    assert compiled._relative(np.nan) == 0.0  # as exp(NaN) >= tiny is False


def test_t1_kernel_equals_numpy():
    rng = np.random.default_rng(1)
    vectors = random_t1_vectors(rng, 400)
    x1, x2 = rng.uniform(-1.3, 1.3, (2, 400))
    out = np.empty(400)
    compiled.t1_eval_many(vectors, x1, x2, ANTECEDENTS, CONSEQUENTS, out)
    # Rounding of nine weighted terms of size <= 160 in another order.
    np.testing.assert_allclose(out, t1_output(vectors, x1, x2), rtol=0, atol=1e-12)
    parallel = np.empty(400)
    compiled.t1_eval_many_parallel(vectors, x1, x2, ANTECEDENTS, CONSEQUENTS, parallel)
    assert parallel.tolist() == out.tolist()  # the same kernel on other threads: exact


def test_other_rule_base_in_the_kernels():
    rng = np.random.default_rng(2)
    base = RuleBase(tuple(map(tuple, rng.integers(0, 3, (5, 2)))),
                    tuple(map(tuple, rng.normal(size=(5, 3)))))
    vectors, x1, x2 = _cases(3, 50)
    work = compiled.work_buffer(5)
    out = np.empty(len(x1))
    for method in TYPE_REDUCERS:
        compiled.it2_eval_many(vectors, x1, x2, base.antecedent_array, base.consequent_array,
                               compiled.method_code(method), work, out)
        # Consequents of size ~1: rounding only.
        np.testing.assert_allclose(out, it2_output(vectors, x1, x2, base, method),
                                   rtol=0, atol=1e-12)


def test_nan_and_nie_tan_interval():
    mf = random_it2_vectors(np.random.default_rng(4), 1)[0]
    work = compiled.work_buffer(9)
    for method in TYPE_REDUCERS:
        code = compiled.method_code(method)
        assert np.isnan(compiled.it2_eval(mf, np.nan, 0.1, ANTECEDENTS, CONSEQUENTS, code, work))
    t1 = random_t1_vectors(np.random.default_rng(4), 1)[0]
    assert np.isnan(compiled.t1_eval(t1, 0.2, np.nan, ANTECEDENTS, CONSEQUENTS))
    left, right = compiled.it2_interval_eval(mf, 0.2, 0.1, ANTECEDENTS, CONSEQUENTS, 4, work)
    assert left == right  # documented: Nie-Tan has no interval, both ends are its output


def test_kernels_are_callable_from_other_njit_code():
    @njit
    def average_voltage(params, z1, z2, antecedents, consequents, work):
        total = 0.0
        for i in range(z1.shape[0]):
            total += compiled.joint_voltage(True, params, 2.0, 0.5, 10.0, 40.0, z1[i], z2[i],
                                            antecedents, consequents, 3, work)
        return total / z1.shape[0]

    rng = np.random.default_rng(5)
    mf = random_it2_vectors(rng, 1)[0]
    z1, z2 = rng.uniform(-1, 1, (2, 64))
    got = average_voltage(mf, z1, z2, ANTECEDENTS, CONSEQUENTS, compiled.work_buffer(9))
    x1, x2 = np.clip(2.0 * z1, -1, 1), np.clip(0.5 * z2, -1, 1)
    expected = np.mean(np.clip(10.0 * it2_output(mf, x1, x2, type_reduction="exact"), -40, 40))
    # Rounding of the fuzzy outputs (1e-12 of ~10 V) averaged over 64 values.
    assert got == pytest.approx(expected, abs=1e-10)


def test_joint_voltage_saturates_and_scales():
    mf = random_it2_vectors(np.random.default_rng(6), 1)[0]
    work = compiled.work_buffer(9)
    for method in TYPE_REDUCERS:
        code = compiled.method_code(method)
        u = compiled.joint_voltage(True, mf, 3.0, 0.2, 1e4, 40.0, 0.9, -0.5, ANTECEDENTS,
                                   CONSEQUENTS, code, work)
        assert abs(u) == 40.0  # exactly the limit: the clip returns it
        u = compiled.joint_voltage(True, mf, 3.0, 0.2, 0.01, 40.0, 0.1, -0.5, ANTECEDENTS,
                                   CONSEQUENTS, code, work)
        expected = 0.01 * it2_output(mf, 0.3, -0.1, type_reduction=method)
        assert u == pytest.approx(expected, abs=1e-14)  # rounding of y (1e-12) times 0.01


@pytest.mark.parametrize("it2", [True, False], ids=["it2", "t1"])
def test_the_memo_gives_every_voltage_the_plain_kernel_gives_to_the_bit(it2):
    # A run's errors: saturated stretches (large errors clip to the same inputs), exact
    # repeats, zeros of both signs, NaN, and ordinary values, in a shuffled order.
    rng = np.random.default_rng(8)
    mf = (random_it2_vectors if it2 else random_t1_vectors)(rng, 1)[0]
    base = [5.0, 6.0, -7.0, 0.0, -0.0, np.nan, 0.01, 0.3, -0.2, 1.0, -1.0, 2e-12]
    z1 = rng.choice(base, 400)
    z2 = rng.choice(base, 400)
    z1[100:160], z2[100:160] = 9.0, -4.0  # a long saturated stretch: the memo's case
    work, memo = compiled.work_buffer(9), np.zeros(compiled.MEMO_SIZE)
    for method in (TYPE_REDUCERS if it2 else ("km",)):
        code = compiled.method_code(method)
        memo[:] = 0.0
        plain = np.array([compiled.joint_voltage(it2, mf, 1.5, 0.8, 30.0, 40.0, a, b,
                                                 ANTECEDENTS, CONSEQUENTS, code, work)
                          for a, b in zip(z1, z2, strict=True)])
        kept = np.array([compiled.joint_voltage_memo(it2, mf, 1.5, 0.8, 30.0, 40.0, a, b,
                                                     ANTECEDENTS, CONSEQUENTS, code, work,
                                                     memo)
                         for a, b in zip(z1, z2, strict=True)])
        assert kept.view(np.uint64).tolist() == plain.view(np.uint64).tolist()


def test_the_memo_is_used_only_for_the_same_clipped_inputs():
    # A memo planted with an output no input gives shows whether it was read.
    mf = random_it2_vectors(np.random.default_rng(9), 1)[0]
    work = compiled.work_buffer(9)

    def voltage(z1, z2, memo):
        return compiled.joint_voltage_memo(True, mf, 1.0, 1.0, 1.0, 40.0, z1, z2, ANTECEDENTS,
                                           CONSEQUENTS, 0, work, memo)

    planted = 7.25
    assert voltage(3.0, -2.0, np.array([1.0, 1.0, -1.0, planted])) == planted  # both clip
    fresh = voltage(3.0, -2.0, np.zeros(compiled.MEMO_SIZE))
    assert fresh != planted
    assert voltage(3.0, -2.0, np.array([0.0, 1.0, -1.0, planted])) == fresh  # flag unset
    assert voltage(0.5, -2.0, np.array([1.0, 1.0, -1.0, planted])) != planted
    assert voltage(-0.0, 0.0, np.array([1.0, 0.0, 0.0, planted])) != planted  # sign of zero
    assert np.isnan(voltage(np.nan, 0.0, np.array([1.0, np.nan, 0.0, planted])))
    memo = np.zeros(compiled.MEMO_SIZE)
    voltage(0.2, 9.0, memo)
    assert memo.tolist()[:3] == [1.0, 0.2, 1.0]  # the clipped inputs are what it keeps


def test_controller_kernel_equals_the_batched_controller():
    rng = np.random.default_rng(7)
    for kind in ("t1", "it2"):
        for method in (TYPE_REDUCERS if kind == "it2" else ("km",)):
            joints = [random_t1_vectors(rng, 2) if kind == "t1" else random_it2_vectors(rng, 2)]
            gains = np.exp(rng.uniform(np.log(0.1), np.log(100.0), (2, 3)))
            v = np.concatenate([np.concatenate((joints[0][j], gains[j])) for j in range(2)])
            controller = FuzzyController.from_vector(kind, v, type_reduction=method)
            states = rng.uniform(-0.5, 0.5, (4, 30, 2))
            batched = controller(*states)
            single = np.array([controller(*(s[i] for s in states)) for i in range(30)])
            # One compiled kernel against the numpy path: y to 1e-12 (rounding of terms
            # <= 160 summed in other orders), so u = k0*y to 1e-12 * k0 per joint.
            assert np.all(np.abs(single - batched) <= 1e-12 * gains[:, 2])
            assert np.abs(batched).max() <= 40.0


def test_unknown_method_name_refused():
    with pytest.raises(ValueError, match=r"type_reduction = 'wm'"):
        compiled.method_code("wm")


def test_kernels_do_not_allocate():
    # NRT statistics count every heap allocation of compiled code (also the wrapping of
    # each array argument on a call from Python); they must be read in a fresh
    # interpreter started with NUMBA_NRT_STATS=1. An njit driver repeats the kernels
    # in its own loop: if they allocated, 101 rounds would count more than one.
    script = textwrap.dedent("""
        import numpy as np
        from numba import njit
        from numba.core.runtime import rtsys
        from flexjoint_mj.fuzzy import PAPER_RULES, compiled

        @njit
        def rounds(n, mf1, mf2, params, t1_params, scales, x, z, a, c, work, out):
            total = 0.0
            for _ in range(n):
                for method in range(5):
                    total += compiled.it2_eval(mf2, 0.3, -0.2, a, c, method, work)
                    compiled.controller_voltages(True, params, scales, 40.0, x, z, z, z,
                                                 a, c, method, work, out)
                    total += out[0]
                total += compiled.t1_eval(mf1, 0.3, -0.2, a, c)
                compiled.controller_voltages(False, t1_params, scales, 40.0, x, z, z, z,
                                             a, c, 0, work, out)
            return total

        mf2 = np.array([-1, .3, .5, 0, .3, .5, 1, .3, .5] * 2)
        mf1 = np.array([-1, .4, 0, .4, 1, .4] * 2)
        args = (mf1, mf2, np.stack([mf2, mf2]), np.stack([mf1, mf1]), np.ones((2, 3)),
                np.array([0.3, -0.2]),
                np.zeros(2), PAPER_RULES.antecedent_array, PAPER_RULES.consequent_array,
                compiled.work_buffer(9), np.empty(2))
        rounds(1, *args)  # compile first
        counts = []
        for n in (1, 101):
            before = rtsys.get_allocation_stats().alloc
            rounds(n, *args)
            counts.append(rtsys.get_allocation_stats().alloc - before)
        print(counts[1] - counts[0])
    """)
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            env=env, check=True)
    assert result.stdout.strip() == "0"  # exact: a count of allocations
