"""The batched compiled twin against closed forms, the numpy model and the per-step loop."""

import math

import numpy as np
import pytest

from flexjoint_mj.params import PAPER_PLANT, PER_JOINT_FIELDS, PlantParams
from flexjoint_mj.twin import plant_kernels as pk

# -- the compiled plant ---------------------------------------------------------------


def _energy(x, p: PlantParams):
    """Total energy of the reduced model, J, written out here for the power balance."""
    q1, q2, qm1, qm2, dq1, dq2, dqm1, dqm2, i1, i2 = x
    m1, m2 = p.m
    l1 = p.l[0]
    lc1, lc2 = p.lc
    # Link kinetic energy: centre of mass velocities of the planar two-link arm.
    v1sq = (lc1 * dq1) ** 2
    v2sq = (l1 * dq1) ** 2 + (lc2 * (dq1 + dq2)) ** 2 + 2 * l1 * lc2 * dq1 * (dq1 + dq2) * math.cos(q2)
    kinetic = 0.5 * (m1 * v1sq + m2 * v2sq + p.I[0] * dq1**2 + p.I[1] * (dq1 + dq2) ** 2)
    kinetic += 0.5 * (p.J[0] * dqm1**2 + p.J[1] * dqm2**2)
    # Heights of the centres of mass, angles from the horizontal.
    potential = p.g * (m1 * lc1 * math.sin(q1) + m2 * (l1 * math.sin(q1) + lc2 * math.sin(q1 + q2)))
    spring = 0.5 * (p.K[0] * (p.r[0] * qm1 - q1) ** 2 + p.K[1] * (p.r[1] * qm2 - q2) ** 2)
    magnetic = 0.5 * (p.L[0] * i1**2 + p.L[1] * i2**2)
    return kinetic + potential + spring + magnetic


def _power_terms(x, u, p: PlantParams):
    dq = x[4:6]
    dqm = x[6:8]
    i = x[8:10]
    coulomb = np.asarray(p.c) * np.tanh(dq / p.coulomb_eps)
    return np.concatenate([
        u * i,
        -np.asarray(p.R) * i**2,
        -np.asarray(p.b) * dq**2,
        -np.asarray(p.B) * dqm**2,
        -coulomb * dq,
    ])


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("params", [PAPER_PLANT, PlantParams(m=(1.3, 1.7), lc=(0.4, 0.6), K=420.0,
                                                             coulomb_eps=1e-2)])
def test_compiled_derivative_obeys_the_power_balance(seed, params):
    """dE/dt along the compiled vector field equals the power in minus the losses."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.uniform(-1.5, 1.5, 2), rng.uniform(-1.5, 1.5, 2) / 0.02,
                        rng.uniform(-2, 2, 2), rng.uniform(-80, 80, 2), rng.uniform(-10, 10, 2)])
    # Springs stretched by at most a few mrad, as in operation (keeps E of order 10 J).
    x[2:4] = (x[0:2] + rng.uniform(-0.02, 0.02, 2)) / np.asarray(params.r)
    u = rng.uniform(-40, 40, 2)
    f = pk.derivative_batch(x, u, params)
    h = 1e-7  # s; central difference along the flow: O(h^2) truncation, 1e-9 W rounding
    rate = (_energy(x + h * f, params) - _energy(x - h * f, params)) / (2 * h)
    terms = _power_terms(x, u, params)
    # The power terms are up to 1e3 W; 1e-6 of their scale sits far above the
    # difference quotient's error and far below any wrong term of the model.
    assert rate == pytest.approx(terms.sum(), abs=1e-6 * np.abs(terms).sum())


@pytest.mark.parametrize("q", [(0.0, 0.0), (0.4, -0.3), (1.0, 1.0), (-0.7, 2.0)])
def test_static_equilibrium_under_constant_voltage(q):
    """At q*, the spring carries gravity, the current holds the rotor: nothing moves."""
    p = PAPER_PLANT
    q1, q2 = q
    m1, m2 = p.m
    grav2 = m2 * p.lc[1] * p.g * math.cos(q1 + q2)
    grav = np.array([(m1 * p.lc[0] + m2 * p.l[0]) * p.g * math.cos(q1) + grav2, grav2])
    stretch = grav / np.asarray(p.K)
    r = np.asarray(p.r)
    current = r * grav / np.asarray(p.Km)
    x = np.concatenate([q, (np.asarray(q) + stretch) / r, np.zeros(4), current])
    u = np.asarray(p.R) * current
    f = pk.derivative_batch(x, u, p)
    # Every term balances to rounding of quantities of order 1e3 (rotor torque / J).
    np.testing.assert_allclose(f, 0.0, atol=1e-9)
    after = pk.rk4_step_batch(np.broadcast_to(x, (3, 10)), u, 5e-4, p)
    np.testing.assert_allclose(after, np.broadcast_to(x, (3, 10)), rtol=0, atol=1e-12)


def test_parameter_rows_follow_the_documented_layout():
    p = PlantParams(R=(1.1, 2.2), K=(400.0, 600.0), coulomb_eps=0.0)
    row = pk.pack_params(p)
    assert row.shape == (pk.N_PARAMS,)
    for index, name in enumerate(pk.PARAM_NAMES):
        if name in ("g", "voltage_limit", "coulomb_eps"):
            assert row[index] == getattr(p, name)
        else:
            field, joint = name[:-1], int(name[-1])
            assert field in PER_JOINT_FIELDS
            assert row[index] == getattr(p, field)[joint - 1]
    # The kernel's hard-coded indices agree with the names.
    assert pk.PARAM_NAMES[pk._RES + 1] == "R2"
    assert pk.PARAM_NAMES[pk._STIFF] == "K1"
    assert pk.PARAM_NAMES[pk._EPS] == "coulomb_eps"
    rows = pk.pack_params([PAPER_PLANT, p])
    assert rows.shape == (2, pk.N_PARAMS)
    assert np.array_equal(rows[1], row)


def test_batched_kernels_equal_row_by_row_exactly():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4, 3, 10))
    u = rng.uniform(-40, 40, size=(4, 3, 2))
    rows = pk.pack_params([PAPER_PLANT, PlantParams(m=(1.1, 2.2)), PAPER_PLANT])
    f = pk.derivative_batch(x, u, rows)
    step = pk.rk4_step_batch(x, u, 5e-4, rows)
    assert f.shape == step.shape == (4, 3, 10)
    for i in range(4):
        for j in range(3):
            assert np.array_equal(f[i, j], pk.derivative_batch(x[i, j], u[i, j], rows[j]))
            assert np.array_equal(step[i, j], pk.rk4_step_batch(x[i, j], u[i, j], 5e-4, rows[j]))


def test_exact_sign_friction_when_eps_is_zero():
    p = PlantParams(coulomb_eps=0.0)
    x = np.zeros(10)
    x[4], x[5] = 1e-9, -1e-9
    f_exact = pk.derivative_batch(x, [0.0, 0.0], p)
    x_still = np.zeros(10)
    f_still = pk.derivative_batch(x_still, [0.0, 0.0], p)
    # A velocity of 1e-9 rad/s switches the full Coulomb torque c = 5 N·m on (sign),
    # at zero velocity it vanishes (sign(0) = 0).
    d_ddq = f_exact[4:6] - f_still[4:6]
    assert np.all(np.abs(d_ddq) > 1.0)


@pytest.mark.parametrize("bad, match", [
    ({"x": np.zeros(9)}, "10 states"),
    ({"u": np.zeros(3)}, "2 voltages"),
    ({"params": np.zeros(5)}, "pack_params"),
])
def test_bad_shapes_are_refused(bad, match):
    args = {"x": np.zeros(10), "u": np.zeros(2), "params": pk.pack_params()}
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        pk.derivative_batch(**args)


def test_bad_step_is_refused():
    with pytest.raises(ValueError, match="dt"):
        pk.rk4_step_batch(np.zeros(10), np.zeros(2), 0.0)
