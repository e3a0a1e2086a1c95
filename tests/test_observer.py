"""The observer-based feedback and the LQR kind, against independent computations.

The design is checked against the closed forms of the model's linear terms, an ODE
solution of the held period, and the limits of the Riccati recursions iterated by brute
force (not scipy's solver); the running observer against an injected constant
disturbance; and every loop (per-step, numpy twin, compiled twin, MuJoCo) against the
others with the observer on.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.integrate

from flexjoint_mj import closed_loop
from flexjoint_mj import observer as ob
from flexjoint_mj.dynamics import mass_matrix
from flexjoint_mj.kinds.files import ParameterFileError, load_controller, save_controller
from flexjoint_mj.lqr import LQRController
from flexjoint_mj.metrics import mrse
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import AnalyticPlant
from flexjoint_mj.scenarios import (
    ConstantPath,
    JointReference,
    Scenario,
    get_scenario,
    with_duration,
)
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.signals import Disturbance
from flexjoint_mj.twin import ControllerBatch, simulate_batch

PERIOD_S = 1e-3
WEIGHTS = ob.LQRWeights(angle=(2e5, 3e5), speed=(0.3, 0.2), integral=(4e4, 2e4))
POINT = (0.3, -0.2)


def _lqr(**changes) -> LQRController:
    return dataclasses.replace(LQRController(WEIGHTS, feedforward="flatness+start"), **changes)


def test_the_linear_model_has_the_closed_forms_of_the_linear_terms():
    a, b, e = ob.linear_model(PAPER_PLANT, POINT)
    p = PAPER_PLANT
    (r, _), (k, _), (j, _) = p.r, p.K, p.J
    # Motor 1's rows (eqs. 2, 7, 8): exact up to the central difference's rounding
    # (steps of 1e-6 on terms that are linear: about 1e-9 relative).
    expected = {(6, 8): p.Km[0] / j, (6, 6): -p.B[0] / j, (6, 2): -r * r * k / j,
                (6, 0): r * k / j, (8, 8): -p.R[0] / p.L[0], (8, 6): -p.Kb[0] / p.L[0],
                (0, 4): 1.0, (2, 6): 1.0}
    for (row, column), value in expected.items():
        assert a[row, column] == pytest.approx(value, rel=1e-7), (row, column)
    inverse = np.linalg.inv(mass_matrix(np.array(POINT), p))
    # The links feel the springs through D(q)^-1 (eq. 1), and a link torque likewise.
    np.testing.assert_allclose(a[4:6, 2:4], inverse * np.array([k * r, p.K[1] * p.r[1]]),
                               rtol=1e-7)
    np.testing.assert_allclose(e[4:6], inverse, rtol=1e-12)
    assert b[8, 0] == 1.0 / p.L[0] and b[9, 1] == 1.0 / p.L[1]


def test_the_held_period_is_the_linear_models_exact_solution():
    design = ob.design_observer(PAPER_PLANT, PERIOD_S, ob.ObserverSettings(
        operating_point_rad=POINT))
    a, b, e = ob.linear_model(PAPER_PLANT, POINT)
    rng = np.random.default_rng(7)
    x0 = rng.normal(size=10) * np.array([1e-3] * 4 + [1e-2] * 4 + [0.1] * 2)
    u, dv, dt = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)

    def rhs(t, x):
        return a @ x + b @ (u + dv) + e @ dt

    solved = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD_S), x0, method="Radau",
                                       rtol=1e-12, atol=1e-15).y[:, -1]
    z = np.concatenate([x0, dv, dt])
    held = design.transition @ z + design.input @ u
    # The ODE solver's own tolerance (1e-12 relative) bounds the difference.
    np.testing.assert_allclose(held[:10], solved, rtol=1e-8, atol=1e-12)
    np.testing.assert_array_equal(held[10:], z[10:])  # the disturbances hold


def test_the_observer_gain_is_the_limit_of_the_kalman_recursion():
    settings = ob.ObserverSettings(operating_point_rad=POINT)
    design = ob.design_observer(PAPER_PLANT, PERIOD_S, settings)
    a, c = design.transition, design.output
    process = np.zeros((14, 14))
    process[10:, 10:] = np.diag([settings.voltage_disturbance_v**2] * 2
                                + [settings.torque_disturbance_nm**2] * 2) * PERIOD_S
    through = a[:10, 10:12]
    process[:10, :10] = (1e-6 * through @ through.T * settings.voltage_disturbance_v**2
                         * PERIOD_S + 1e-18 * np.eye(10))
    noise = np.diag([settings.link_noise_rad**2] * 2 + [settings.rotor_noise_rad**2] * 2)
    covariance = np.eye(14)
    for _ in range(200_000):  # the filter's own recursion until it stops moving
        gain = covariance @ c.T @ np.linalg.inv(c @ covariance @ c.T + noise)
        updated = a @ (covariance - gain @ c @ covariance) @ a.T + process
        if np.max(np.abs(updated - covariance)) <= 1e-16 * np.max(np.abs(covariance)):
            break
        covariance = 0.5 * (updated + updated.T)
    gain = covariance @ c.T @ np.linalg.inv(c @ covariance @ c.T + noise)
    # The recursion stops within about 1e-13 of its limit; the gain's entries span many
    # decades, so each is compared against its column's scale.
    scale = np.max(np.abs(gain), axis=0)
    np.testing.assert_allclose(design.gain / scale, gain / scale, atol=1e-7)
    error_dynamics = (np.eye(14) - design.gain @ c) @ a
    assert np.max(np.abs(np.linalg.eigvals(error_dynamics))) < 1.0


def test_the_lqr_gain_is_the_limit_of_the_riccati_recursion():
    gains = ob.lqr_feedback(PAPER_PLANT, PERIOD_S, WEIGHTS, POINT)
    transition, _ = ob._discrete_error_model(PAPER_PLANT, PERIOD_S, POINT)
    design = ob.design_observer(PAPER_PLANT, PERIOD_S, ob.ObserverSettings(
        operating_point_rad=POINT))
    a = np.zeros((12, 12))
    a[:10, :10] = transition[:10, :10]
    a[10:, 10:] = np.eye(2)
    a[10, 0] = a[11, 1] = -PERIOD_S
    b = np.zeros((12, 2))
    b[:10] = design.input[:10]
    q = np.diag(np.r_[WEIGHTS.angle, [ob._ROTOR_WEIGHT] * 2, WEIGHTS.speed,
                      [ob._ROTOR_WEIGHT] * 4, WEIGHTS.integral])
    r = np.diag(WEIGHTS.effort)
    p = q.copy()
    for _ in range(400_000):  # dynamic programming backwards until the cost-to-go settles
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        updated = q + a.T @ p @ (a - b @ k)
        if np.max(np.abs(updated - p)) <= 1e-15 * np.max(np.abs(p)):
            break
        p = 0.5 * (updated + updated.T)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    scale = np.max(np.abs(k), axis=0)
    full = np.hstack([gains.state[:, :10], gains.integral])
    np.testing.assert_allclose(full / scale, k / scale, atol=1e-6)
    assert np.max(np.abs(np.linalg.eigvals(a - b @ full))) < 1.0


def test_the_batched_riccati_solver_agrees_with_scipys():
    import scipy.linalg

    a, b = ob._lqr_system(PAPER_PLANT, PERIOD_S, POINT)
    rng = np.random.default_rng(11)
    count = 12
    weights = np.ones((count, 2, 4))
    weights[:, :, 0] = 10 ** rng.uniform(2, 9, (count, 2))  # the kind's whole box
    weights[:, :, 1] = 10 ** rng.uniform(-3, 5, (count, 2))
    weights[:, :, 2] = 10 ** rng.uniform(2, 11, (count, 2))
    weights[:, :, 3] = 10 ** rng.uniform(-1, 1, (count, 2))
    packed = ob.lqr_feedback_rows(PAPER_PLANT, PERIOD_S, weights.reshape(-1, 8), POINT)
    for i in range(count):
        diagonal = np.full(12, ob._ROTOR_WEIGHT)
        diagonal[[0, 1]], diagonal[[4, 5]] = weights[i, :, 0], weights[i, :, 1]
        diagonal[10:] = weights[i, :, 2]
        effort = np.diag(weights[i, :, 3])
        p = scipy.linalg.solve_discrete_are(a, b, np.diag(diagonal), effort)
        k = np.linalg.solve(effort + b.T @ p @ b, b.T @ p @ a)
        full = np.hstack([packed[i, :, :10], packed[i, :, 14:]])
        # Two solvers of an equation whose solution spans twelve decades: agreement to
        # 1e-8 of each column's scale (measured 3e-10 at worst over the box).
        scale = np.max(np.abs(k), axis=0)
        np.testing.assert_allclose(full / scale, k / scale, atol=1e-8)


def test_the_disturbance_gain_holds_the_links_against_constant_disturbances():
    a, b, e = ob.linear_model(PAPER_PLANT, POINT)
    gains = ob.lqr_feedback(PAPER_PLANT, PERIOD_S, WEIGHTS, POINT)
    rng = np.random.default_rng(3)
    for _ in range(3):
        d = rng.normal(size=4)
        # A steady state of the continuous model under u = -K_x δx - K_d d with the links
        # where the plan has them and nothing moving: six equations (the accelerations
        # and the currents' rates) in the four rotor angles and currents. They have an
        # exact solution only if K_d holds the links; least squares finds it.
        free = [2, 3, 8, 9]
        rows = [4, 5, 6, 7, 8, 9]
        k_x, k_d = gains.state[:, :10], gains.state[:, 10:]
        closed = a - b @ k_x
        forcing = b @ (d[0:2] - k_d @ d) + e @ d[2:4]
        shift = np.linalg.lstsq(closed[np.ix_(rows, free)], -forcing[rows], rcond=None)[0]
        x = np.zeros(10)
        x[free] = shift
        u = -(k_x @ x) - k_d @ d
        residual = a @ x + b @ (u + d[0:2]) + e @ d[2:4]
        np.testing.assert_allclose(residual, 0.0, atol=1e-9)


class _ConstantVoltage:
    """A constant voltage on both motors (a disturbance object of the loops)."""

    def __init__(self, volts):
        self.volts = np.asarray(volts, dtype=float)

    def voltage(self, t):
        return np.broadcast_to(self.volts, np.shape(t) + (2,)).copy()


def test_the_estimates_converge_to_an_injected_constant_disturbance(monkeypatch):
    # Without Coulomb friction: near zero speed its smoothed form is a damping of c/eps
    # (5000 N·m·s/rad) that creeps, which the torque estimate rightly absorbs (0.1 N·m
    # measured) and which would blur what is checked here.
    model = dataclasses.replace(PAPER_PLANT, c=(0.0, 0.0))
    hold = Scenario(name="hold-test", description="holding at q0", q0=POINT, start="holding",
                    duration_s=4.0, reference=JointReference(ConstantPath(POINT[0]),
                                                             ConstantPath(POINT[1])))
    runs = []
    original = closed_loop.observer_run

    def keep(*args, **kwargs):
        runs.append(original(*args, **kwargs))
        return runs[-1]

    monkeypatch.setattr(closed_loop, "observer_run", keep)
    controller = _lqr(observer=ob.ObserverSettings(operating_point_rad=POINT),
                      feedforward="flatness")
    plant = AnalyticPlant(model, control_period=PERIOD_S, integrator="auto")
    trajectory = closed_loop.run(plant, controller, hold,
                                 disturbance=_ConstantVoltage([2.0, -1.0]),
                                 feedforward_model=model)
    estimate = runs[0].filtered[0]
    # At rest the linear model is exact (the electrics are linear, the links held where
    # the plan has them), so the estimates are the injected disturbance up to their
    # filter's settling after 4 s (measured 3e-13 V) and rounding.
    np.testing.assert_allclose(estimate[10:12], [2.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(estimate[12:14], 0.0, atol=1e-9)
    # The links are held: the integral's slow mode leaves 2e-6 rad at 4 s.
    error = trajectory.q_ref[-500:] - trajectory.state[-500:, 0:2]
    assert np.max(np.abs(error)) < 1e-5


def _short(name="tracking", seconds=1.5):
    return with_duration(get_scenario(name), seconds)


@pytest.mark.slow
@pytest.mark.parametrize("delay_s,told", [(0.0, 0.0), (2e-3, 2e-3)])
def test_every_twin_loop_agrees_with_the_per_step_loop(delay_s, told):
    # Through the planned start (0.57 s) and a pulse: every branch of the observer runs.
    scenario = _short(seconds=1.0)
    settings = ob.ObserverSettings(delay_s=told)
    vectors = np.array([[2e5, 0.3, 4e4, 3e5, 0.2, 2e4], [1e5, 3.0, 1e5, 1e5, 1.0, 1e5]])
    batch = ControllerBatch("lqr", vectors, feedforward="flatness+start", observer=settings)
    pulse = Disturbance(amplitude_v=1.0, period_s=1.0, delay_s=0.3)
    common = dict(disturbance=pulse, delay_s=delay_s, sensors=REALISTIC, record=True,
                  integrator="auto")
    compiled = simulate_batch(batch, scenario, **common)
    numpy_twin = simulate_batch(batch, scenario, backend="numpy", **common)
    for index, vector in enumerate(vectors):
        controller = LQRController.from_vector(vector, observer=settings,
                                               feedforward="flatness+start")
        plant = AnalyticPlant(PAPER_PLANT, control_period=PERIOD_S, integrator="auto")
        per_step = closed_loop.run(plant, controller, scenario, disturbance=pulse,
                                   delay_s=delay_s, sensors=REALISTIC,
                                   feedforward_model=PAPER_PLANT)
        # Rounding only: the matrix products sum in different orders (BLAS, numba).
        for other in (compiled, numpy_twin):
            np.testing.assert_allclose(other.voltage[index], per_step.voltage, atol=1e-9)
            assert other.mrse[index] == pytest.approx(mrse(per_step.error), rel=1e-9)


@pytest.mark.slow
def test_a_fuzzy_kind_on_the_observer_agrees_across_loops():
    from flexjoint_mj.controllers import shipped_controller

    scenario = _short()
    controller = dataclasses.replace(shipped_controller("t1", "tracking"),
                                     observer=ob.ObserverSettings(),
                                     feedforward="flatness+start")
    batch = ControllerBatch.from_controllers([controller])
    assert batch.observer == ob.ObserverSettings()
    common = dict(sensors=REALISTIC, record=True, integrator="auto")
    compiled = simulate_batch(batch, scenario, **common)
    numpy_twin = simulate_batch(batch, scenario, backend="numpy", **common)
    plant = AnalyticPlant(PAPER_PLANT, control_period=PERIOD_S, integrator="auto")
    per_step = closed_loop.run(plant, controller, scenario, sensors=REALISTIC,
                               feedforward_model=PAPER_PLANT)
    for other in (compiled, numpy_twin):
        np.testing.assert_allclose(other.voltage[0], per_step.voltage, atol=1e-9)


@pytest.mark.slow
def test_mujoco_per_step_and_the_mujoco_twin_agree_with_the_observer():
    from flexjoint_mj.plant import MujocoPlant

    scenario = _short(seconds=1.0)
    controller = _lqr()
    batch = ControllerBatch.from_controllers([controller])
    twin = simulate_batch(batch, scenario, plant="mujoco", sensors=REALISTIC, record=True,
                          integrator="auto")
    plant = MujocoPlant(PAPER_PLANT, control_period=PERIOD_S, integrator="auto")
    per_step = closed_loop.run(plant, controller, scenario, sensors=REALISTIC,
                               feedforward_model=PAPER_PLANT)
    np.testing.assert_allclose(twin.voltage[0], per_step.voltage, atol=1e-9)


def test_an_lqr_file_round_trips_and_bad_observer_keys_are_refused(tmp_path):
    controller = _lqr(observer=ob.ObserverSettings(delay_s=5e-3, link_noise_rad=1e-4))
    path = tmp_path / "lqr.json"
    save_controller(controller, path)
    assert load_controller(path) == controller
    data = json.loads(path.read_text())
    assert data["observer"]["delay_s"] == 5e-3 and data["controller"] == "lqr"
    for change, words in [({"link_noise": 1e-4}, "no key 'link_noise'"),
                          ({"voltage_disturbance_v": -1.0}, "must be a positive number"),
                          ({"operating_point_rad": [0.1]}, "two link angles")]:
        bad = json.loads(path.read_text())
        bad["observer"].update(change)
        bad_path = tmp_path / "bad.json"
        bad_path.write_text(json.dumps(bad))
        with pytest.raises(ParameterFileError, match=words):
            load_controller(bad_path)
    bad = json.loads(path.read_text())
    bad["joints"][1]["speed"] = 0.0
    bad_path.write_text(json.dumps(bad))
    with pytest.raises(ParameterFileError, match=r"joints\[1\].speed = 0.0"):
        load_controller(bad_path)


def test_a_fuzzy_file_carries_its_observer(tmp_path):
    from flexjoint_mj.controllers import shipped_controller

    controller = dataclasses.replace(shipped_controller("it2", "tracking"),
                                     observer=ob.ObserverSettings())
    path = tmp_path / "it2.json"
    save_controller(controller, path)
    assert load_controller(path) == controller
    assert load_controller(path).observer == ob.ObserverSettings()


def test_a_batch_refuses_lqr_weights_that_are_not_positive():
    with pytest.raises(ValueError, match="controller 1: joint 2 integral = -1.0"):
        ControllerBatch("lqr", [[1e5, 1.0, 1e5, 1e5, 1.0, 1e5],
                                [1e5, 1.0, 1e5, 1e5, 1.0, -1.0]])


def test_a_told_delay_that_is_not_whole_periods_is_refused():
    with pytest.raises(ValueError, match="whole number"):
        ob.design_observer(PAPER_PLANT, PERIOD_S, ob.ObserverSettings(delay_s=1.5e-3))


@pytest.mark.slow
def test_the_shipped_lqr_tracks_and_rejects_the_papers_pulses_on_mujoco():
    from flexjoint_mj.controllers import shipped_controller

    controller = shipped_controller("lqr", "tracking")
    assert controller.observer is not None and controller.feedforward == "flatness+start"
    batch = ControllerBatch.from_controllers([controller])
    scenario = get_scenario("tracking")
    figures = {}
    for amplitude in (0.0, 4.0):
        result = simulate_batch(batch, scenario, plant="mujoco", sensors=REALISTIC,
                                disturbance=Disturbance(amplitude) if amplitude else None,
                                feedforward_model=PAPER_PLANT)
        figures[amplitude] = (float(result.mrse[0]), result.total_variation[0])
    # The deployable targets on MuJoCo through the realistic encoders: nominal MRSE at
    # most 1.3e-3 rad and 300 V of total variation per motor; the paper's 4 V pulse
    # train at most 2.5e-3 rad and 400 V (the shipped fuzzy controllers reach 3.6e-2 to
    # 0.11 rad there).
    assert figures[0.0][0] <= 1.3e-3 and np.all(figures[0.0][1] <= 300.0)
    assert figures[4.0][0] <= 2.5e-3 and np.all(figures[4.0][1] <= 400.0)
