"""The adaptive feed-forward (flexjoint_mj.adaptation): its estimator against the batch
Bayesian least-squares solution; what it identifies on plants off the model, against
their constants in closed form; every loop (per step on either plant, compiled and
numpy twin) alike; what it is for (a back-EMF error); files and validation."""

import dataclasses

import numpy as np
import pytest
from scipy.signal import lfilter

import flexjoint_mj  # noqa: F401  (GL backend before mujoco)
from flexjoint_mj.adaptation import (
    EQUATION_NOISE_V,
    PRIOR_SPREAD,
    Estimator,
    filter_coefficient,
    motor_equations,
)
from flexjoint_mj.baselines import PDController
from flexjoint_mj.closed_loop import run
from flexjoint_mj.feedforward import FEEDFORWARD_MODES, is_adaptive, planned_voltages_mode
from flexjoint_mj.kinds.files import (
    ParameterFileError,
    controller_from_dict,
    controller_to_dict,
    with_feedforward,
    with_integral,
)
from flexjoint_mj.metrics import compute_metrics
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import AnalyticPlant, MujocoPlant
from flexjoint_mj.scenarios import JointReference, Scenario, SmoothMovePath
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.signals import Disturbance
from flexjoint_mj.twin import ControllerBatch, simulate_batch

# As tests/test_integral.py: the loops share the arithmetic and differ by libm rounding
# (near 1e-13 over a stable loop); smooth friction (eps = 1e-2) keeps that rounding from
# growing at a sticking joint.
SAME_LOOP_RTOL = 1e-9
VOLTAGE_ATOL_V = 1e-9
PLANT = PAPER_PLANT.replace(coulomb_eps=1e-2)
# A plant off the model: every motor constant the estimator sees is wrong by 10-20 %.
OFF_MODEL = PLANT.replace(Kb=(0.208, 0.3), Km=(0.286, 0.234), R=(1.84, 1.44), K=(560.0, 450.0),
                          J=(2.3e-4, 1.8e-4))
MOVES = JointReference(SmoothMovePath((0.3, 1.6, 2.0, 2.9), (0.0, 0.5, 0.5, 0.1)),
                       SmoothMovePath((0.5, 1.8, 2.2, 3.0), (0.0, -0.4, -0.4, 0.2)))
PD_GAINS = np.array([30.0, 1.5, 30.0, 1.0])  # V/rad, V·s/rad


def _moves(duration_s=3.0, start="holding"):
    return Scenario("moves", "smooth moves", duration_s=duration_s, reference=MOVES,
                    start=start)


def _pd(mode="flatness+adaptive", integral=(40.0, 40.0)):
    return with_integral(dataclasses.replace(PDController.from_vector(PD_GAINS),
                                             feedforward=mode), integral)


def _truth(plant):
    """Each joint's (a, b, c) of ``plant`` in closed form (the module's equation)."""
    return np.array([e.coefficients for e in motor_equations(plant)])


# -- the estimator against batch least squares ------------------------------------------

def test_the_estimator_is_bayesian_least_squares_on_the_filtered_equation():
    # Arbitrary smooth angles and voltages (not a plant's): the recursion must equal the
    # posterior mean of the linear-Gaussian model on the filtered regressors, solved at
    # once, whatever the data.
    period, samples = 1e-3, 600
    rng = np.random.default_rng(3)
    t = np.arange(samples) * period
    rotor = np.stack([20 * np.sin(3 * t) + 0.01 * rng.standard_normal(samples),
                      -15 * np.sin(2 * t + 0.4)], axis=-1)
    link = np.stack([0.4 * np.sin(3 * t), -0.3 * np.sin(2 * t + 0.4) + 0.05], axis=-1)
    voltage = (np.stack([8 * np.cos(3 * t), 5 * np.sin(5 * t)], axis=-1)
               + rng.normal(0, 1, (samples, 2)))
    estimator = Estimator(PAPER_PLANT, period, 1)
    for j in range(samples):
        estimator.update(link[None, j], rotor[None, j], voltage[None, j - 1] if j else
                         np.zeros((1, 2)))
    a = filter_coefficient(period)
    nominal = _truth(PAPER_PLANT)
    ratio = np.asarray(PAPER_PLANT.r)
    deflection = ratio * rotor - link
    speed = np.diff(rotor, axis=0) / period  # speed[j - 1] is s_j
    for joint in range(2):
        # regressors of j = 2 .. N-1, filtered from zero; least squares uses j >= 3
        x = np.stack([np.diff(speed[:, joint]) / period, speed[1:, joint],
                      0.5 * (deflection[2:, joint] + deflection[1:-1, joint])], axis=-1)
        phi = lfilter([1 - a], [1, -a], x, axis=0)[1:]
        y = lfilter([1 - a], [1, -a], voltage[1:-1, joint])[1:]
        prior = np.diag(1.0 / (PRIOR_SPREAD * nominal[joint]) ** 2)
        noise = EQUATION_NOISE_V ** 2
        theta = nominal[joint] + np.linalg.solve(prior + phi.T @ phi / noise,
                                                 phi.T @ (y - phi @ nominal[joint]) / noise)
        # RLS and the direct solve differ by rounding only; the information matrix's
        # condition number here is near 1e7, so 1e-6 relative leaves room for it.
        np.testing.assert_allclose(estimator.estimate[0, joint], theta, rtol=1e-6)
    # the correction: the identified minus the nominal back-EMF and spring terms, at the
    # last period's speed and the last deflection
    expected = ((estimator.estimate[0, :, 1] - nominal[:, 1]) * speed[-1]
                + (estimator.estimate[0, :, 2] - nominal[:, 2]) * deflection[-1])
    np.testing.assert_allclose(estimator.correction_v()[0], expected, rtol=1e-12)


def test_it_corrects_nothing_before_two_measurements_and_starts_at_the_prior():
    estimator = Estimator(PAPER_PLANT, 1e-3, 4)
    np.testing.assert_array_equal(estimator.correction_v(), np.zeros((4, 2)))
    np.testing.assert_array_equal(estimator.estimate[2], _truth(PAPER_PLANT))
    estimator.update(np.zeros((4, 2)), np.ones((4, 2)), np.zeros((4, 2)))
    np.testing.assert_array_equal(estimator.correction_v(), np.zeros((4, 2)))


# -- what it identifies -----------------------------------------------------------------

@pytest.mark.parametrize("settings", [{}, {"delay_s": 0.003, "sensors": REALISTIC}],
                         ids=["ideal", "delayed-encoders"])
def test_it_identifies_the_motors_of_a_plant_off_its_model(settings):
    # Run on OFF_MODEL with the feed-forward believing the paper's plant: the final
    # estimates of b (back-EMF) and c (spring current) are the plant's own, in closed
    # form. b is learnt from the moves' speeds: 1 % (measured 0.2-0.3 %, the dropped
    # inductance term). c is learnt from the changes of the gravity load, which are
    # slower, so the prior still holds some of it back after the moves and 3 s of
    # holding: 2.5 % (measured 0.2 % and 1.2 %; 2.7 % on joint 2 right after the
    # moves). The same through a 3 ms delay and the encoders: the estimator pairs each
    # delayed measurement with the voltage of its own period.
    trajectory = run(AnalyticPlant(OFF_MODEL), _pd(), _moves(duration_s=6.0), params=OFF_MODEL,
                     feedforward_model=PLANT, **settings)
    estimate, truth = np.array(trajectory.meta["motor_estimates"]), _truth(OFF_MODEL)
    np.testing.assert_allclose(estimate[:, 1], truth[:, 1], rtol=0.01)
    np.testing.assert_allclose(estimate[:, 2], truth[:, 2], rtol=0.025)
    # and the model was far off: 10-20 % on each
    assert np.all(np.abs(truth[:, 1:] / _truth(PLANT)[:, 1:] - 1.0) > 0.08)


def test_on_its_own_model_the_estimate_stays_at_the_prior():
    trajectory = run(AnalyticPlant(PLANT), _pd(), _moves(), params=PLANT,
                     feedforward_model=PLANT)
    estimate = np.array(trajectory.meta["motor_estimates"])
    # measured under 0.03 %: the dropped inductance term
    np.testing.assert_allclose(estimate[:, 1:], _truth(PLANT)[:, 1:], rtol=0.005)


def test_it_takes_away_most_of_the_error_a_back_emf_error_leaves():
    # Back-EMF 20 % low on both motors: the feed-forward's Kb·θm' is too large, an error
    # that follows the speed of the moves. Identified online, most of it goes.
    plant = PLANT.replace(Kb=(0.208, 0.208))
    scenario = _moves()
    fixed = run(AnalyticPlant(plant), _pd("flatness"), scenario, feedforward_model=PLANT)
    adaptive = run(AnalyticPlant(plant), _pd(), scenario, feedforward_model=PLANT)
    assert compute_metrics(adaptive).mrse < 0.5 * compute_metrics(fixed).mrse


# -- every loop alike ---------------------------------------------------------------------

@pytest.mark.parametrize("settings", [
    {"feedforward": "flatness+adaptive", "start": "holding"},
    {"feedforward": "flatness+start+adaptive", "start": "rest", "sensors": REALISTIC,
     "delay_s": 0.004, "disturbance": Disturbance(1.5)},
])
def test_every_loop_runs_the_adaptive_feedforward_alike(settings):
    settings = dict(settings)
    scenario = _moves(start=settings.pop("start"))
    controller = _pd(settings.pop("feedforward"))
    trajectory = run(AnalyticPlant(OFF_MODEL), controller, scenario, feedforward_model=PLANT,
                     **settings)
    expected = compute_metrics(trajectory)
    batch = ControllerBatch.from_controllers([controller])
    for backend in ("compiled", "numpy"):
        result = simulate_batch(batch, scenario, params=OFF_MODEL, record=True,
                                backend=backend, feedforward_model=PLANT, **settings)
        assert float(result.mrse[0]) == pytest.approx(expected.mrse, rel=SAME_LOOP_RTOL)
        np.testing.assert_allclose(result.voltage[0], trajectory.voltage, rtol=0,
                                   atol=VOLTAGE_ATOL_V)
    # and the adaptation changed the run
    fixed = run(AnalyticPlant(OFF_MODEL), with_feedforward(controller, planned_voltages_mode(
        controller.feedforward)), scenario, feedforward_model=PLANT, **settings)
    assert abs(compute_metrics(fixed).mrse - expected.mrse) > 0.05 * expected.mrse


def test_mujoco_per_step_and_the_mujoco_twin_run_it_alike():
    controller = _pd("flatness+start+adaptive")
    scenario = _moves(duration_s=1.5, start="rest")
    trajectory = run(MujocoPlant(OFF_MODEL), controller, scenario, feedforward_model=PLANT)
    result = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                            params=OFF_MODEL, plant="mujoco", record=True,
                            feedforward_model=PLANT)
    assert float(result.mrse[0]) == pytest.approx(compute_metrics(trajectory).mrse,
                                                  rel=SAME_LOOP_RTOL)
    np.testing.assert_allclose(result.voltage[0], trajectory.voltage, rtol=0,
                               atol=VOLTAGE_ATOL_V)


def test_a_batch_mixes_plants_with_one_estimator_each():
    # Each run identifies its own plant: a batch of two plants runs each as alone.
    controller = _pd()
    scenario = _moves(duration_s=2.0)
    plants = [OFF_MODEL, PLANT.replace(Kb=(0.3, 0.22))]
    both = simulate_batch(ControllerBatch.from_controllers([controller] * 2), scenario,
                          params=plants, feedforward_model=PLANT)
    for index, plant in enumerate(plants):
        alone = simulate_batch(ControllerBatch.from_controllers([controller]), scenario,
                               params=[plant], feedforward_model=PLANT)
        assert float(both.mrse[index]) == float(alone.mrse[0])


# -- modes and files ------------------------------------------------------------------------

def test_the_modes_name_their_voltages_and_their_adaptation():
    assert [m for m in FEEDFORWARD_MODES if is_adaptive(m)] == ["flatness+adaptive",
                                                                "flatness+start+adaptive"]
    assert planned_voltages_mode("flatness+start+adaptive") == "flatness+start"
    assert planned_voltages_mode("flatness+adaptive") == "flatness"
    assert planned_voltages_mode("none") == "none"
    with pytest.raises(ValueError, match="feedforward = 'adaptive'"):
        is_adaptive("adaptive")


@pytest.mark.parametrize("mode", FEEDFORWARD_MODES)
def test_a_parameter_file_carries_every_mode(mode):
    data = controller_to_dict(_pd(mode))
    assert data.get("feedforward_adaptive", False) is is_adaptive(mode)
    assert controller_from_dict(data).feedforward == mode


@pytest.mark.parametrize("keys, words", [
    ({"feedforward": "flatness", "feedforward_adaptive": "yes"},
     "feedforward_adaptive = 'yes': give true or false"),
    ({"feedforward_adaptive": True}, "needs feedforward 'flatness', not 'none'"),
])
def test_a_bad_adaptive_key_is_refused_with_one_line(keys, words):
    data = {key: value for key, value in controller_to_dict(_pd("none")).items()
            if not key.startswith("feedforward")}
    with pytest.raises(ParameterFileError, match=words) as caught:
        controller_from_dict({**data, **keys})
    assert "\n" not in str(caught.value)
