"""Integral action on the error (flexjoint_mj.integral): its rule, worked by hand; the
twin's kernel against that rule and against the integral's closed form on recorded
runs; every loop (per step on either plant, compiled and numpy twin) alike; what it is
for (a resistance error's steady offset); files and validation."""

import dataclasses
import pickle

import numpy as np
import pytest

import flexjoint_mj  # noqa: F401  (GL backend before mujoco)
from flexjoint_mj.baselines import PDController, pd_voltages
from flexjoint_mj.closed_loop import run
from flexjoint_mj.fuzzy import FuzzyController
from flexjoint_mj.integral import NO_INTEGRAL, check_integral_gain, integral_step
from flexjoint_mj.kinds.files import (
    ParameterFileError,
    controller_from_dict,
    controller_to_dict,
    with_integral,
)
from flexjoint_mj.metrics import compute_metrics
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import AnalyticPlant, MujocoPlant
from flexjoint_mj.scenarios import JointReference, Scenario, SmoothMovePath
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.signals import Disturbance, disturbance_samples
from flexjoint_mj.twin import ControllerBatch, simulate_batch

# The loops evaluate the same kernels and the same integral arithmetic; the per-step
# loop's law is numpy where the twin's is compiled, which differ by libm rounding (near
# 1e-13 over a stable loop, as tests/test_twin.py states for the loops without
# integral). Smooth friction (eps = 1e-2) keeps rounding from growing at a sticking
# joint, as there.
SAME_LOOP_RTOL = 1e-9
VOLTAGE_ATOL_V = 1e-9
PLANT = PAPER_PLANT.replace(coulomb_eps=1e-2)
# Smooth moves (four continuous derivatives) that the flatness feed-forward follows,
# ending at rest from 2.9 s on.
MOVES = JointReference(SmoothMovePath((0.3, 1.6, 2.0, 2.9), (0.0, 0.5, 0.5, 0.1)),
                       SmoothMovePath((0.5, 1.8, 2.2, 3.0), (0.0, -0.4, -0.4, 0.2)))
PD_GAINS = np.array([8.0, 0.4, 6.0, 0.3])  # V/rad, V·s/rad: mild, never at the limit


def _moves(duration_s=3.0, start="holding"):
    return Scenario("moves", "smooth moves", duration_s=duration_s, reference=MOVES,
                    start=start)


def _pd(gains=PD_GAINS, integral=(40.0, 60.0), feedforward="flatness"):
    return with_integral(dataclasses.replace(PDController.from_vector(gains),
                                             feedforward=feedforward), integral)


# -- the rule, by hand ---------------------------------------------------------------------

def test_the_integral_step_follows_its_rule_in_every_case():
    T, U, V = 1e-3, 40.0, 40.0  # s, controller limit, plant limit (V)
    # columns: u0, z, gain, error, added -> expected u, z'
    cases = [
        (1.0, 2.0, 10.0, 0.1, 0.0, 3.0, 2.0 + 1e-3 * 10.0 * 0.1),    # inside: integrates
        (39.0, 5.0, 10.0, 0.1, 0.0, 40.0, 5.0),    # controller at +U, error pushes up: held
        (39.0, 5.0, 10.0, -0.1, 0.0, 40.0, 5.0 - 1e-3),     # ... error turns: unwinds
        (10.0, 0.0, 10.0, 0.2, 35.0, 10.0, 0.0),   # plant at +V (45 V asked), pushing: held
        (10.0, 0.0, 10.0, -0.2, 35.0, 10.0, -2e-3),  # ... the other way: integrates
        (-39.0, -5.0, 10.0, -0.1, 0.0, -40.0, -5.0),  # the low side, mirrored
        (-10.0, 0.0, 10.0, -0.2, -35.0, -10.0, 0.0),
        (-10.0, 0.0, 10.0, 0.2, -35.0, -10.0, 2e-3),
        (-0.0, 0.0, 0.0, 0.3, 0.0, -0.0, 0.0),     # no gain: u0 as it is, sign of zero too
        (39.0, 5.0, 0.0, 0.1, 0.0, 39.0, 5.0),     # no gain: the integral plays no part
    ]
    data = np.array(cases)
    u, z = integral_step(data[:, 0], data[:, 1], data[:, 2], data[:, 3], data[:, 4], T, U, V)
    np.testing.assert_allclose(u, data[:, 5], rtol=0, atol=1e-15)
    np.testing.assert_allclose(z, data[:, 6], rtol=0, atol=1e-15)
    assert np.signbit(u[8]), "a joint without integral keeps the law's -0.0"


# -- the twin's kernel against the rule and the closed form ------------------------------

def _pd_law(gains, trajectory, limit):
    """The PD law's voltages from a recorded run's errors (ideal sensors, no delay)."""
    error = trajectory.q_ref - trajectory.state[:, 0:2]
    rate = trajectory.dq_ref - trajectory.state[:, 4:6]
    return pd_voltages(gains.reshape(2, 2), error, rate, 0.0, limit), error


def test_the_twins_integral_is_the_sum_of_the_errors_it_saw():
    # A run that never reaches a limit: the controller's voltage is the PD law plus
    # T·k_I times the sum of the errors of the periods before (forward rectangle rule).
    # The plant's resistances are 20 % above the feed-forward's, so there is an error.
    controller = _pd()
    scenario = _moves()
    result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                            params=PLANT.replace(R=(1.92, 1.92)), feedforward_model=PLANT,
                            record=True)
    trajectory = result.trajectory(0)
    assert result.clipped[0] == 0
    law, error = _pd_law(PD_GAINS, trajectory, controller.voltage_limit)
    assert np.max(np.abs(law)) < controller.voltage_limit
    period = scenario.control_period_s
    before = np.vstack([np.zeros((1, 2)), np.cumsum(error[:-1], axis=0)])
    expected = law + period * np.array(controller.integral_gain) * before
    steps = scenario.n_steps
    # The sums differ from the kernel's running sum by rounding only (1e-12 V here).
    np.testing.assert_allclose(trajectory.controller_voltage[:steps], expected[:steps],
                               rtol=0, atol=VOLTAGE_ATOL_V)
    assert np.max(np.abs(expected[:steps] - law[:steps])) > 0.1, "the integral must matter"


def test_the_twins_integral_holds_at_the_limits_as_the_rule_says():
    # Large pulses push the plant into its ±40 V limit, and a stiff integral winds the
    # controller into its own: stepping the rule over the recorded errors and law
    # voltages gives every recorded controller voltage.
    controller = _pd(gains=np.array([30.0, 1.0, 25.0, 0.8]), integral=(400.0, 600.0),
                     feedforward="none")
    scenario = _moves()
    disturbance = Disturbance(35.0)
    result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                            params=PLANT, record=True, disturbance=disturbance)
    trajectory = result.trajectory(0)
    assert result.clipped[0] > 50, "the plant's limit must act"
    law, error = _pd_law(np.array([30.0, 1.0, 25.0, 0.8]), trajectory,
                         controller.voltage_limit)
    added = disturbance_samples(disturbance, trajectory.time_s)  # no feed-forward here
    gains = np.array(controller.integral_gain)
    z = np.zeros(2)
    held = 0
    for k in range(scenario.n_steps):
        u, after = integral_step(law[k], z, gains, error[k], added[k],
                                 scenario.control_period_s, controller.voltage_limit,
                                 PLANT.voltage_limit)
        np.testing.assert_allclose(trajectory.controller_voltage[k], u, rtol=0,
                                   atol=VOLTAGE_ATOL_V)
        held += int(np.count_nonzero((after == z) & (error[k] != 0.0)))
        z = after
    assert held > 20, "the run must hold the integral at a limit"


# -- every loop alike ------------------------------------------------------------------------

def _it2_controller():
    from flexjoint_mj.search_space import search_space

    space = search_space("it2")
    vector = space.decode(np.full(space.dims, 0.5))
    return FuzzyController.from_vector("it2", vector, type_reduction="km")


@pytest.mark.parametrize("kind", ["pd", "it2"])
@pytest.mark.parametrize("settings", [
    {"feedforward": "flatness", "start": "holding"},
    {"feedforward": "flatness+start", "start": "rest", "sensors": REALISTIC},
    {"feedforward": "none", "start": "holding", "delay_s": 0.005,
     "disturbance": Disturbance(3.0)},
])
def test_every_loop_runs_the_integral_alike(kind, settings):
    settings = dict(settings)
    scenario = _moves(start=settings.pop("start"))
    mode = settings.pop("feedforward")
    base = (PDController.from_vector(PD_GAINS) if kind == "pd" else _it2_controller())
    controller = with_integral(dataclasses.replace(base, feedforward=mode), (40.0, 60.0))
    trajectory = run(AnalyticPlant(PLANT), controller, scenario, **settings)
    expected = compute_metrics(trajectory)
    batch = ControllerBatch.from_controllers([controller])
    np.testing.assert_array_equal(batch.integral_gains, [[40.0, 60.0]])
    for backend in ("compiled", "numpy"):
        result = simulate_batch(batch, scenario, params=PLANT, record=True, backend=backend,
                                **settings)
        assert float(result.mrse[0]) == pytest.approx(expected.mrse, rel=SAME_LOOP_RTOL)
        np.testing.assert_allclose(result.controller_voltage[0],
                                   trajectory.controller_voltage, rtol=0,
                                   atol=VOLTAGE_ATOL_V)
    # and the integral changed the run
    plain = run(AnalyticPlant(PLANT), dataclasses.replace(controller, integral_gain=(0, 0)),
                scenario, **settings)
    assert abs(compute_metrics(plain).mrse - expected.mrse) > 1e-3 * expected.mrse


def test_mujoco_per_step_and_the_mujoco_twin_run_the_integral_alike():
    controller = _pd(feedforward="flatness+start")
    scenario = _moves(duration_s=1.0, start="rest")
    trajectory = run(MujocoPlant(PLANT), controller, scenario)
    result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                            params=PLANT, plant="mujoco", record=True)
    assert float(result.mrse[0]) == pytest.approx(compute_metrics(trajectory).mrse,
                                                  rel=SAME_LOOP_RTOL)
    np.testing.assert_allclose(result.controller_voltage[0], trajectory.controller_voltage,
                               rtol=0, atol=VOLTAGE_ATOL_V)


def test_each_run_of_a_batch_integrates_with_its_own_gains():
    # A batch mixing a controller without integral and one with it runs each as its own
    # batch runs it, to the bit: the kernel reads every run's gains, not the first's.
    plain = dataclasses.replace(PDController.from_vector(PD_GAINS), feedforward="flatness")
    stiff = with_integral(plain, (40.0, 60.0))
    scenario = _moves()
    plant = PLANT.replace(R=(1.92, 1.92))  # an offset for the integral to act on

    def voltages(controllers):
        return simulate_batch(ControllerBatch.from_controllers(controllers), scenario,
                              params=plant, feedforward_model=PLANT,
                              record=True).controller_voltage

    mixed = voltages([plain, stiff])
    np.testing.assert_array_equal(mixed[0], voltages([plain])[0])
    np.testing.assert_array_equal(mixed[1], voltages([stiff])[0])
    assert not np.array_equal(mixed[0], mixed[1])


# -- what it is for -------------------------------------------------------------------------

def test_the_integral_removes_the_steady_offset_of_a_resistance_error():
    # The feed-forward believes the nominal winding resistance; the plant's is 20 % higher,
    # so the holding voltage falls short and a PD leaves the links off the reference at
    # rest. The integral takes the offset away. (Without Coulomb friction, on whose
    # stick-slip an integral hunts at about 2e-3 rad instead of converging.)
    nominal = PLANT.replace(c=(0.0, 0.0))
    plant = nominal.replace(R=(1.6 * 1.2, 1.6 * 1.2))
    scenario = _moves(duration_s=10.0)
    gains = np.array([50.0, 3.0, 100.0, 2.0])
    offsets = []
    for integral in (NO_INTEGRAL, (40.0, 60.0)):
        controller = _pd(gains=gains, integral=integral)
        result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                                params=plant, feedforward_model=nominal, record=True)
        trajectory = result.trajectory(0)
        last = trajectory.time_s >= 9.0
        offsets.append(np.max(np.abs(trajectory.error[last])))
    without, with_integral_rad = offsets
    assert without > 1e-2  # rad: the PD's offset (measured 1.7e-2)
    assert with_integral_rad < 1e-3 * without  # measured 1.5e-5 rad: decaying still


# -- files and validation ------------------------------------------------------------------

def test_a_parameter_file_carries_the_integral_gain():
    controller = _pd()
    data = controller_to_dict(controller)
    assert data["integral_gain"] == [40.0, 60.0]
    assert controller_from_dict(data) == controller
    plain = controller_to_dict(dataclasses.replace(controller, integral_gain=(0.0, 0.0)))
    assert "integral_gain" not in plain  # files without integral are as before
    assert controller_from_dict(plain).integral_gain == NO_INTEGRAL


@pytest.mark.parametrize("value, words", [
    ([1.0], "give two numbers"), ("ab", "give two numbers"), ([1.0, -2.0], "integral_gain[1]"),
    ([float("nan"), 1.0], "integral_gain[0]"), ([True, 1.0], "integral_gain[0]"),
    ([1.0, "x"], "integral_gain[1]"),
])
def test_a_bad_integral_gain_is_refused_with_one_line(value, words):
    data = {**controller_to_dict(_pd()), "integral_gain": value}
    with pytest.raises(ParameterFileError) as error:
        controller_from_dict(data)
    assert words in str(error.value) and "\n" not in str(error.value)
    with pytest.raises(ValueError, match="integral_gain"):
        check_integral_gain(value)


def test_a_batch_carries_one_pair_per_controller_and_pickles():
    first, second = _pd(integral=(1.0, 2.0)), _pd(integral=(3.0, 4.0))
    batch = ControllerBatch.from_controllers([first, second])
    np.testing.assert_array_equal(batch.integral_rows(), [[1.0, 2.0], [3.0, 4.0]])
    again = pickle.loads(pickle.dumps(batch))
    np.testing.assert_array_equal(again.integral_gains, batch.integral_gains)
    assert ControllerBatch("pd", PD_GAINS).integral_rows().tolist() == [[0.0, 0.0]]
    with pytest.raises(ValueError, match="integral_gain"):
        ControllerBatch("pd", PD_GAINS, integral_gain=(1.0, -1.0))
    with pytest.raises(ValueError, match="integral_gain"):
        ControllerBatch("pd", [PD_GAINS] * 2, integral_gain=[[1.0, 2.0]] * 3)
