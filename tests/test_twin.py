"""The batched compiled twin against closed forms, the numpy model and the per-step loop."""

import dataclasses
import math
import pathlib

import numpy as np
import pytest
from numba import njit

from flexjoint_mj.fuzzy import compiled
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
    v2sq = ((l1 * dq1) ** 2 + (lc2 * (dq1 + dq2)) ** 2
            + 2 * l1 * lc2 * dq1 * (dq1 + dq2) * math.cos(q2))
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


# -- closed loops ---------------------------------------------------------------------

import flexjoint_mj  # noqa: E402,F401  (GL backend before mujoco)
from flexjoint_mj.baselines import PDController  # noqa: E402
from flexjoint_mj.closed_loop import run  # noqa: E402
from flexjoint_mj.fuzzy import FuzzyController  # noqa: E402
from flexjoint_mj.metrics import compute_metrics, sign_changes, total_variation  # noqa: E402
from flexjoint_mj.plant import AnalyticPlant, MujocoPlant  # noqa: E402
from flexjoint_mj.scenarios import (  # noqa: E402
    JointReference,
    Scenario,
    SmoothMovePath,
    get_scenario,
    with_duration,
)
from flexjoint_mj.search_space import search_space  # noqa: E402
from flexjoint_mj.signals import Disturbance  # noqa: E402
from flexjoint_mj.twin import BACKENDS, BatchResult, ControllerBatch, simulate_batch  # noqa: E402

# Agreement of the twin with the per-step path: both integrate the same equations
# with the same RK4 and evaluate the same compiled inference, so they differ only by
# the rounding of numba's and numpy's libm; over a stable 10,000-step loop that stays
# near 1e-13 (measured), and 1e-9 is the requirement of docs/controllers.md.
SAME_LOOP_RTOL = 1e-9


def _t1_vector(k1, k2, k0, sigma=0.4):
    return [-1.0, sigma, 0.0, sigma, 1.0, sigma] * 2 + [k1, k2, k0]


def _it2_vector(k1, k2, k0, lower=0.3, upper=0.5):
    return [-1.0, lower, upper, 0.0, lower, upper, 1.0, lower, upper] * 2 + [k1, k2, k0]


# Stable controllers of each kind (docs/controllers.md: Kp = 150 k0 k1 and Kd = 10 k0 k2 inside
# the stable band), different per joint so that joint mix-ups show.
T1_VECTOR = np.array(_t1_vector(0.05, 0.02, 5.0) + _t1_vector(0.04, 0.03, 6.0))
IT2_VECTOR = np.array(_it2_vector(0.05, 0.02, 5.0) + _it2_vector(0.04, 0.03, 6.0, 0.2, 0.45))
PD_VECTOR = np.array([20.0, 2.0, 15.0, 1.5])
SHORT_S = 2.0  # s: per-step AnalyticPlant runs cost 0.25 s per simulated second


def _per_step_controller(kind, vector, type_reduction="km", gravity_compensation=False):
    if kind == "pd":
        return PDController.from_vector(vector, gravity_compensation=gravity_compensation)
    return FuzzyController.from_vector(kind, vector, type_reduction=type_reduction)


def _vector(kind):
    return {"t1": T1_VECTOR, "it2": IT2_VECTOR, "pd": PD_VECTOR}[kind]


@pytest.mark.parametrize("scenario_name", ["setpoint", "sine"])
@pytest.mark.parametrize("kind, type_reduction", [("t1", "km"), ("it2", "km"), ("it2", "exact")])
@pytest.mark.parametrize("modifier", [{}, {"disturbance": Disturbance(2.0)}, {"delay_s": 0.2}])
def test_twin_equals_the_per_step_loop_on_the_analytic_plant(scenario_name, kind,
                                                             type_reduction, modifier):
    scenario = with_duration(get_scenario(scenario_name), SHORT_S)
    vector = _vector(kind)
    controller = _per_step_controller(kind, vector, type_reduction)
    expected = compute_metrics(run(AnalyticPlant(), controller, scenario, **modifier)).mrse
    batch = ControllerBatch.from_controllers([controller])
    result = simulate_batch(batch, scenario, **modifier)
    assert result.mrse.shape == (1,)
    assert not result.failed[0]
    assert float(result.mrse[0]) == pytest.approx(expected, rel=SAME_LOOP_RTOL)


@pytest.mark.parametrize("gravity_compensation", [False, True])
def test_pd_twin_equals_the_per_step_pd_loop(gravity_compensation):
    scenario = with_duration(get_scenario("tracking"), SHORT_S)
    # The tracking scenario with the paper's stiff friction (eps = 1e-3) is chaotic
    # at rest (see test_tracking_at_default_friction_is_chaotic); eps = 1e-2 is not.
    params = PAPER_PLANT.replace(coulomb_eps=1e-2)
    controller = _per_step_controller("pd", PD_VECTOR, gravity_compensation=gravity_compensation)
    expected = compute_metrics(run(AnalyticPlant(params), controller, scenario)).mrse
    batch = ControllerBatch("pd", PD_VECTOR, gravity_compensation=gravity_compensation)
    result = simulate_batch(batch, scenario, params=params)
    assert float(result.mrse) == pytest.approx(expected, rel=SAME_LOOP_RTOL)


def test_tracking_at_default_friction_is_chaotic_only_under_rk4():
    """Why the 1e-9 agreement was once tested away from sticking joints.

    RK4 at 0.5 ms is outside its stability region for the Coulomb friction's slope
    c/eps = 5000 N·m·s/rad near zero velocity, so a joint at rest chatters, and the
    chatter amplifies rounding: one ulp of K moves the MRSE of the per-step path itself
    by far more than 1e-9. The adaptive scheme treats the friction implicitly (an
    L-stable ESDIRK): a sticking joint stays put, the one-ulp nudge leaves the MRSE
    where it was (measured: relative change 0), and the twin agrees with the numpy
    path to rounding.
    """
    scenario = with_duration(get_scenario("tracking"), 4.0)
    batch = ControllerBatch("t1", T1_VECTOR)
    nudged = PAPER_PLANT.replace(K=tuple(np.nextafter(np.asarray(PAPER_PLANT.K), np.inf)))
    rk4 = {"integrator": "rk4"}
    reference = simulate_batch(batch, scenario, backend="numpy", **rk4)
    reference_nudged = simulate_batch(batch, scenario, backend="numpy", params=nudged, **rk4)
    twin = simulate_batch(batch, scenario, **rk4)
    spread = abs(float(reference_nudged.mrse) / float(reference.mrse) - 1.0)
    gap = abs(float(twin.mrse) / float(reference.mrse) - 1.0)
    assert spread > 1e-11
    # 1e-5: a few orders above the measured spread (1e-8 .. 1e-6), far below a real
    # modelling difference.
    assert gap < 1e-5
    reference = simulate_batch(batch, scenario, backend="numpy")
    reference_nudged = simulate_batch(batch, scenario, backend="numpy", params=nudged)
    twin = simulate_batch(batch, scenario)
    assert float(reference_nudged.mrse) == pytest.approx(float(reference.mrse), rel=1e-12)
    assert float(twin.mrse) == pytest.approx(float(reference.mrse), rel=SAME_LOOP_RTOL)


def _sane_batch(kind, count, seed):
    """Random MFs from the search space, with gains in the stable band."""
    rng = np.random.default_rng(seed)
    space = search_space(kind)
    vectors = space.decode(rng.uniform(size=(count, space.dims)))
    per_joint = space.dims // 2
    for joint in range(2):
        gains = slice(joint * per_joint + per_joint - 3, joint * per_joint + per_joint)
        vectors[:, gains] = np.column_stack([rng.uniform(0.02, 0.08, count),
                                             rng.uniform(0.01, 0.04, count),
                                             rng.uniform(3.0, 8.0, count)])
    return vectors


@pytest.mark.parametrize("kind", ["t1", "it2", "pd"])
def test_compiled_equals_numpy_reference_with_per_run_plants(kind):
    scenario = with_duration(get_scenario("setpoint"), SHORT_S)
    vectors = (_sane_batch(kind, 6, seed=11) if kind != "pd"
               else np.random.default_rng(2).uniform([5, 0.5, 5, 0.5], [40, 3, 40, 3], (6, 4)))
    rng = np.random.default_rng(5)
    # Monte-Carlo plants: +-20 % on masses, stiffness and resistance. Friction eps is
    # 1e-2 so that no run chatters at rest (test_tracking_at_default_friction_is_chaotic)
    # and the whole state series can be compared, not only the MRSE.
    plants = [PAPER_PLANT.replace(m=tuple(np.asarray(PAPER_PLANT.m) * rng.uniform(0.8, 1.2, 2)),
                                  K=float(500 * rng.uniform(0.8, 1.2)),
                                  R=float(1.6 * rng.uniform(0.8, 1.2)), coulomb_eps=1e-2)
              for _ in range(3)] * 2
    options = {"gravity_compensation": True} if kind == "pd" else {}
    batch = ControllerBatch(kind, vectors, **options)
    compiled = simulate_batch(batch, scenario, params=plants, record=True,
                              disturbance=Disturbance(1.0), delay_s=0.05)
    reference = simulate_batch(batch, scenario, params=plants, record=True,
                               disturbance=Disturbance(1.0), delay_s=0.05, backend="numpy")
    assert not np.any(compiled.failed)
    np.testing.assert_allclose(compiled.mrse, reference.mrse, rtol=SAME_LOOP_RTOL)
    # States: rounding differences of 1e-13 rad grow to the 1e-10 level over the run;
    # 1e-8 absolute (rad, rad/s, A) is far below any modelling difference.
    np.testing.assert_allclose(compiled.state, reference.state, rtol=0, atol=1e-8)
    np.testing.assert_allclose(compiled.voltage, reference.voltage, rtol=0, atol=1e-6)
    # Each run's own plant really is simulated: the same controller on another plant
    # gives another MRSE.
    alone = simulate_batch(ControllerBatch(kind, vectors[:1], **options),
                           scenario, params=plants[1], disturbance=Disturbance(1.0), delay_s=0.05)
    assert abs(float(alone.mrse[0]) / compiled.mrse[0] - 1.0) > 1e-6


@pytest.mark.parametrize("type_reduction", ["km", "ekm", "eiasc", "exact", "nie-tan"])
def test_every_reducer_compiled_equals_numpy(type_reduction):
    scenario = with_duration(get_scenario("sine"), 1.0)
    batch = ControllerBatch("it2", _sane_batch("it2", 3, seed=8), type_reduction=type_reduction)
    compiled = simulate_batch(batch, scenario)
    reference = simulate_batch(batch, scenario, backend="numpy")
    np.testing.assert_allclose(compiled.mrse, reference.mrse, rtol=SAME_LOOP_RTOL)
    if type_reduction != "nie-tan":
        # The interval reducers land on the same switch points: the same loop.
        exact = simulate_batch(ControllerBatch("it2", batch.vectors, type_reduction="exact"),
                               scenario)
        np.testing.assert_allclose(compiled.mrse, exact.mrse, rtol=SAME_LOOP_RTOL)


@pytest.mark.parametrize("kind", ["t1", "it2"])
def test_twin_agrees_with_mujoco_within_one_percent(kind):
    scenario = get_scenario("setpoint")
    controller = _per_step_controller(kind, _vector(kind))
    mujoco_mrse = compute_metrics(run(MujocoPlant(), controller, scenario)).mrse
    twin = simulate_batch(ControllerBatch(kind, _vector(kind)), scenario)
    # The bound; the measured gap is of order 1e-12 (MuJoCo's stage-wise RK4).
    assert float(twin.mrse) == pytest.approx(mujoco_mrse, rel=1e-2)


@pytest.mark.parametrize("integrator, rotor_inertia", [("rk4", 1e-8), ("ark", 1e-22)])
def test_divergence_is_flagged_and_costed_infinite(integrator, rotor_inertia):
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    # A 1e-8 kg·m² rotor makes the rotor mode far too fast for RK4 at 0.5 ms; the
    # adaptive scheme resolves that one with small steps, and gives up (below its 1 ns
    # floor) only for a mode near 5e10 rad/s (1e-22 kg·m²).
    stiff = PAPER_PLANT.replace(J=rotor_inertia)
    batch = ControllerBatch("t1", np.stack([T1_VECTOR, T1_VECTOR]))
    for backend in ("compiled", "numpy"):
        result = simulate_batch(batch, scenario, params=[PAPER_PLANT, stiff], record=True,
                                backend=backend, integrator=integrator)
        assert result.failed.tolist() == [False, True]
        assert np.isfinite(result.mrse[0]) and result.mrse[1] == np.inf
        assert 0.0 < result.failure_time_s[1] < 0.1 and np.isnan(result.failure_time_s[0])
        stop = int(round(result.failure_time_s[1] / 1e-3))
        assert np.all(np.isnan(result.state[1, stop:]))
        assert np.all(np.isfinite(result.state[1, :stop]))
        metrics = result.metric_arrays()
        assert np.isnan(metrics["mrse"][1]) and np.isfinite(metrics["mrse"][0])
    per_step = run(AnalyticPlant(stiff, integrator=integrator),
                   _per_step_controller("t1", T1_VECTOR), scenario)
    assert per_step.diverged
    assert per_step.meta["stop_time_s"] == pytest.approx(float(result.failure_time_s[1]),
                                                         abs=1e-12)


def test_batch_shape_threads_and_batch_composition_change_nothing():
    scenario = with_duration(get_scenario("sine"), 1.0)
    vectors = _sane_batch("it2", 6, seed=3).reshape(2, 3, 42)
    batch = ControllerBatch("it2", vectors)
    together = simulate_batch(batch, scenario, record=True, threads=2)
    alone = simulate_batch(batch, scenario, record=True, threads=1)
    assert together.mrse.shape == (2, 3)
    assert together.state.shape == (2, 3, 1001, 10)
    assert together.voltage.shape == together.controller_voltage.shape == (2, 3, 1001, 2)
    # Each run is its own deterministic loop: exact equality is owed.
    assert np.array_equal(together.mrse, alone.mrse)
    assert np.array_equal(together.state, alone.state)
    single = simulate_batch(ControllerBatch("it2", vectors[1, 2]), scenario)
    assert float(single.mrse) == together.mrse[1, 2]


def test_results_feed_the_shared_metrics_and_trajectories():
    scenario = with_duration(get_scenario("setpoint"), 3.0)
    batch = ControllerBatch("t1", np.stack([T1_VECTOR, 0.5 * T1_VECTOR + 0.5 * T1_VECTOR]))
    result = simulate_batch(batch, scenario, record=True, delay_s=0.01,
                            disturbance=Disturbance(4.0))
    assert isinstance(result, BatchResult)
    arrays = result.metric_arrays()
    # MRSE from the recorded errors (numpy's pairwise sum) and from the kernel's running
    # sum differ by rounding of a 3001-term mean only.
    np.testing.assert_allclose(arrays["mrse"], result.mrse, rtol=1e-12)
    per_step = run(AnalyticPlant(), _per_step_controller("t1", T1_VECTOR), scenario,
                   delay_s=0.01, disturbance=Disturbance(4.0))
    trajectory = result.trajectory(0)
    assert trajectory.state.shape == per_step.state.shape
    np.testing.assert_allclose(trajectory.measured, per_step.measured, rtol=0, atol=1e-9)
    np.testing.assert_allclose(trajectory.voltage, per_step.voltage, rtol=0, atol=1e-7)
    np.testing.assert_allclose(trajectory.controller_voltage, per_step.controller_voltage,
                               rtol=0, atol=1e-7)
    mine, theirs = compute_metrics(trajectory).to_dict(), compute_metrics(per_step).to_dict()
    for name, value in theirs.items():
        # Same code on series equal to 1e-9: equal figures to well within 1e-6
        # (counts and settling times are exactly equal unless a sample sits on a band
        # edge, which these runs do not). None stands for NaN (never settled).
        if value is None or isinstance(value, bool):
            assert mine[name] == value, name
        elif isinstance(value, list) and None in value:
            assert [v is None for v in mine[name]] == [v is None for v in value], name
        else:
            np.testing.assert_allclose(mine[name], value, rtol=1e-6, atol=1e-9, err_msg=name)


def test_cost_caps_stop_only_runs_that_exceed_them():
    scenario = with_duration(get_scenario("setpoint"), 2.0)
    vectors = _sane_batch("t1", 6, seed=4)
    batch = ControllerBatch("t1", vectors)
    full = simulate_batch(batch, scenario)
    caps = full.mrse * np.array([0.5, 0.999, 1.0, 1.001, 2.0, np.inf])
    capped = simulate_batch(batch, scenario, cost_caps=caps, record=True)
    assert capped.capped.tolist() == [True, True, False, False, False, False]
    # A capped run reports a lower bound above its cap; the others are untouched.
    assert np.all(capped.mrse[:2] > caps[:2]) and np.all(capped.mrse[:2] <= full.mrse[:2])
    assert np.array_equal(capped.mrse[2:], full.mrse[2:])
    assert not np.any(capped.failed)
    stop = int(np.argmax(np.isnan(capped.state[0, :, 0])))
    assert 0 < stop < 2001 and np.all(np.isnan(capped.state[0, stop:]))
    with pytest.raises(ValueError, match="cap"):
        capped.trajectory(0)
    capped.trajectory(3)
    with pytest.raises(ValueError, match="compiled back end"):
        simulate_batch(batch, scenario, cost_caps=caps, backend="numpy")
    with pytest.raises(ValueError, match="NaN"):
        simulate_batch(batch, scenario, cost_caps=np.full(6, np.nan))
    with pytest.raises(ValueError, match="broadcast"):
        simulate_batch(batch, scenario, cost_caps=np.ones(4))


@pytest.mark.parametrize("kwargs, match", [
    ({"controllers": "t1"}, "ControllerBatch"),
    ({"scenario": "setpoint"}, "Scenario"),
    ({"delay_s": 5.0}, "not shorter than the run"),
    ({"delay_s": 0.0105}, "whole number"),
    ({"timestep_s": 3e-4}, "impossible time step"),
    ({"threads": 0}, "threads"),
    ({"backend": "gpu"}, "backend"),
    ({"params": [PAPER_PLANT] * 3}, "one per run"),
    ({"disturbance": 2.0}, "Disturbance"),
    ({"divergence_bound": -1.0}, "divergence_bound"),
])
def test_bad_arguments_are_refused(kwargs, match):
    args = {"controllers": ControllerBatch("t1", np.stack([T1_VECTOR] * 2)),
            "scenario": with_duration(get_scenario("setpoint"), 1.0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        simulate_batch(args.pop("controllers"), args.pop("scenario"), **args)


@pytest.mark.parametrize("kind, vector, match", [
    ("t3", T1_VECTOR, "unknown controller kind"),
    ("t1", IT2_VECTOR, "30 values"),
    ("t1", np.r_[T1_VECTOR[:-1], 0.0], r"controller 0: joint 2 k0 = 0\.0"),
    ("t1", np.r_[T1_VECTOR[:-1], np.nan], "must be finite"),
    ("it2", np.r_[IT2_VECTOR[:1], 0.6, IT2_VECTOR[2:]], "sigma_lower must be <= sigma_upper"),
    ("it2", np.r_[IT2_VECTOR[:1], -0.1, IT2_VECTOR[2:]], "sigma must be > 0"),
    ("t1", np.r_[2.0, T1_VECTOR[1:]], "ordered N <= Z <= P"),
    ("pd", np.array([1.0, -1.0, 1.0, 1.0]), r"joint 1 kd = -1\.0 must be >= 0"),
])
def test_bad_controller_vectors_are_refused(kind, vector, match):
    with pytest.raises(ValueError, match=match):
        ControllerBatch(kind, vector)


def test_bad_batch_settings_are_refused():
    with pytest.raises(ValueError, match="type_reduction"):
        ControllerBatch("it2", IT2_VECTOR, type_reduction="centroid")
    with pytest.raises(ValueError, match="voltage_limit"):
        ControllerBatch("t1", T1_VECTOR, voltage_limit=0.0)
    with pytest.raises(ValueError, match="mix the kinds"):
        ControllerBatch.from_controllers([_per_step_controller("t1", T1_VECTOR),
                                          _per_step_controller("it2", IT2_VECTOR)])
    batch = ControllerBatch.from_controllers([_per_step_controller("it2", IT2_VECTOR)] * 2)
    assert batch.shape == (2,) and np.array_equal(batch.rows()[1], IT2_VECTOR)
    result = simulate_batch(batch, with_duration(get_scenario("setpoint"), 1.0))
    with pytest.raises(ValueError, match="record=True"):
        result.metric_arrays()


def test_kernel_caches_follow_the_sources_they_compile_in(monkeypatch, tmp_path):
    """A changed dependency digest flushes the kernels' numba caches; an unchanged one not."""
    import sys
    import types

    from flexjoint_mj import _kernel_cache
    from flexjoint_mj.twin import loop_kernels

    loop_kernels.kernel()  # the stamp exists once the kernel has been compiled or loaded
    flushed = []
    for dispatcher in (loop_kernels.simulate_runs, loop_kernels._run_one):
        monkeypatch.setattr(dispatcher._cache, "flush",
                            lambda name=dispatcher.__name__: flushed.append(name))
    source = tmp_path / "dependency.py"
    source.write_text("x = 1\n")
    module = types.ModuleType("fake_dependency")
    module.__file__ = str(source)
    monkeypatch.setitem(sys.modules, "fake_dependency", module)
    kernels = (loop_kernels.simulate_runs, loop_kernels._run_one)
    stamp_name = "test-dependencies.sha256"
    stamp = pathlib.Path(loop_kernels.simulate_runs._cache.cache_path) / stamp_name
    try:
        _kernel_cache.drop_stale(kernels, ("fake_dependency",), stamp_name)
        assert sorted(flushed) == ["_run_one", "simulate_runs"], "a new digest flushes"
        flushed.clear()
        _kernel_cache.drop_stale(kernels, ("fake_dependency",), stamp_name)
        assert flushed == [], "an unchanged digest keeps the cache"
        source.write_text("x = 2\n")
        _kernel_cache.drop_stale(kernels, ("fake_dependency",), stamp_name)
        assert sorted(flushed) == ["_run_one", "simulate_runs"], "a changed source flushes"
    finally:
        stamp.unlink(missing_ok=True)


# A smooth reference (four continuous derivatives) the feed-forward can follow.
SMOOTH_REFERENCE = JointReference(
    SmoothMovePath((0.3, 1.6, 2.0, 2.9), (0.0, 0.5, 0.5, 0.1)),
    SmoothMovePath((0.5, 1.8, 2.2, 3.0), (0.0, -0.4, -0.4, 0.2)))


@pytest.mark.parametrize("kind", ["pd", "it2"])
@pytest.mark.parametrize("mode, start", [("flatness", "holding"), ("flatness+start", "rest")])
def test_feedforward_and_voltage_figures_match_the_per_step_loop(kind, mode, start):
    """With a reference feed-forward (and with the planned start from rest), the twin's
    run and its voltage figures (total variation, reversals, clipped periods) are the
    per-step loop's, on a plant whose friction is smooth enough for rounding not to
    grow (eps = 1e-2)."""
    plant = PAPER_PLANT.replace(coulomb_eps=1e-2)
    scenario = Scenario("smooth", "smooth", duration_s=3.0, reference=SMOOTH_REFERENCE,
                        start=start)
    vector = {"pd": np.array([8.0, 0.4, 6.0, 0.3]), "it2": IT2_VECTOR}[kind]
    controller = dataclasses.replace(_per_step_controller(kind, vector), feedforward=mode)
    trajectory = run(AnalyticPlant(plant), controller, scenario)
    expected = compute_metrics(trajectory)
    batch = ControllerBatch.from_controllers([controller])
    assert batch.feedforward == mode
    weight = 0.02  # rad/V
    result = simulate_batch(batch, scenario, params=plant, record=True,
                            variation_weight=weight)
    assert float(result.mrse[0]) == pytest.approx(expected.mrse, rel=SAME_LOOP_RTOL)
    np.testing.assert_allclose(result.voltage[0], trajectory.voltage, rtol=0, atol=1e-9)
    held = trajectory.voltage
    np.testing.assert_allclose(result.total_variation[0], total_variation(held),
                               rtol=1e-9)
    np.testing.assert_array_equal(result.reversals[0], sign_changes(held[:-1], 0.5))
    cost = expected.mrse + weight * np.sum(total_variation(held)) / held.shape[0]
    assert float(result.cost[0]) == pytest.approx(cost, rel=SAME_LOOP_RTOL)
    assert result.clipped[0] == trajectory.meta["clipped_periods"]
    # Without feedback the feed-forward alone reproduces the record's added voltage.
    assert trajectory.meta["feedforward"] == mode


def test_voltage_figures_of_compiled_and_numpy_back_ends_agree():
    scenario = with_duration(get_scenario("setpoint"), 1.0)
    batch = ControllerBatch("t1", _sane_batch("t1", 5, seed=3))
    runs = {backend: simulate_batch(batch, scenario, backend=backend, variation_weight=0.05,
                                    reversal_band_v=0.2, disturbance=Disturbance(30.0))
            for backend in BACKENDS}
    compiled, numpy_path = runs["compiled"], runs["numpy"]
    # Counts are exact; sums of the same voltages differ only by summation order.
    np.testing.assert_array_equal(compiled.reversals, numpy_path.reversals)
    np.testing.assert_array_equal(compiled.clipped, numpy_path.clipped)
    assert np.any(compiled.clipped > 0), "the 30 V pulses must make the plant clip"
    np.testing.assert_allclose(compiled.total_variation, numpy_path.total_variation,
                               rtol=1e-9)
    np.testing.assert_allclose(compiled.cost, numpy_path.cost, rtol=SAME_LOOP_RTOL)
    assert np.all(compiled.cost > compiled.mrse)


# -- the fuzzy laws' memo -----------------------------------------------------------------
# Laws that always infer: the package's plain kernel, no state (compiled once, cached).


@njit(cache=True)
def _plain_it2_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    size = row.shape[0]
    return compiled.joint_voltage(True, row[:size - 3], row[size - 3], row[size - 2],
                                  row[size - 1], limit, z1, z2, ints, floats, mode, work)


@njit(cache=True)
def _plain_t1_law(row, z1, z2, u_kind, limit, period_s, mode, ints, floats, state, work):
    size = row.shape[0]
    return compiled.joint_voltage(False, row[:size - 3], row[size - 3], row[size - 2],
                                  row[size - 1], limit, z1, z2, ints, floats, mode, work)


@pytest.mark.parametrize("kind", ["it2", "t1"])
def test_the_fuzzy_laws_memo_leaves_every_run_as_it_was_to_the_bit(kind, monkeypatch):
    # The twin's fuzzy laws skip the inference where the clipped inputs repeat. Against
    # laws that always infer (the plain kernel, no state), random controllers on the set
    # point, where large errors clip the inputs for long stretches, end the same.
    from flexjoint_mj.fuzzy import laws
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.search_space import search_space
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    plain_law = _plain_it2_law if kind == "it2" else _plain_t1_law
    space = search_space(kind)
    vectors = space.decode(np.random.default_rng(12).uniform(space.lower, space.upper,
                                                             (24, len(space.lower))))
    scenario = get_scenario("setpoint")
    settings = dict(variation_weight=0.01, record=True)
    memo = simulate_batch(ControllerBatch(kind, vectors, feedforward="flatness"), scenario,
                          **settings)
    monkeypatch.setattr(laws, f"{kind}_law", plain_law)
    monkeypatch.setattr(laws, "STATE_SIZE", 0)
    plain = simulate_batch(ControllerBatch(kind, vectors, feedforward="flatness"), scenario,
                           **settings)
    for name in ("mrse", "cost", "evaluations", "total_variation", "reversals", "state",
                 "controller_voltage"):
        got, expected = getattr(memo, name), getattr(plain, name)
        assert np.asarray(got).tobytes() == np.asarray(expected).tobytes(), name
    # The memo was used: inputs repeating their predecessor exactly, as the law sees them.
    _, q_ref, dq_ref = scenario.sampled_reference()
    per_joint = vectors.shape[1] // 2
    repeats = 0
    for joint in range(2):
        k1 = vectors[:, joint * per_joint + per_joint - 3, None]
        k2 = vectors[:, joint * per_joint + per_joint - 2, None]
        x1 = np.clip(k1 * (q_ref[None, :-1, joint] - memo.state[:, :-1, joint]), -1, 1)
        x2 = np.clip(k2 * (dq_ref[None, :-1, joint] - memo.state[:, :-1, 4 + joint]), -1, 1)
        repeats += np.sum((x1[:, 1:] == x1[:, :-1]) & (x2[:, 1:] == x2[:, :-1]))
    assert repeats > 0.05 * 2 * x1.size
