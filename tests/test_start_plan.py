"""The planned start: from the scenario's initial state onto the reference.

Independent checks: the planned voltages played open loop on the analytic plant
(integrated by the plant, not by the plan's algebra) from the rest state; the plan's
flat state at t = 0 against the rest state of :mod:`flexjoint_mj.dynamics`; the end
conditions by evaluating the polynomial; the voltages after the plan against the
flatness feed-forward; the loops (per-step and twin) against each other.
"""

import dataclasses

import numpy as np
import pytest

from flexjoint_mj import dynamics
from flexjoint_mj.closed_loop import scenario_feedforward
from flexjoint_mj.feedforward import desired_state, feedforward_voltages
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import AnalyticPlant
from flexjoint_mj.scenarios import (
    ConstantPath,
    JointReference,
    Scenario,
    SmoothMovePath,
    get_scenario,
)
from flexjoint_mj.start_plan import (
    PLAN_GRID_S,
    StartPlan,
    initial_offsets,
    plan_model,
    plan_start,
    planned_feedforward_voltages,
)

TRACKING = get_scenario("tracking")
FRICTIONLESS = PAPER_PLANT.replace(c=0.0)


def _plan(scenario=TRACKING, model=PAPER_PLANT, **settings):
    derivatives = scenario.reference_derivatives(4)
    return plan_start(derivatives, scenario.initial_state(model), scenario.control_period_s,
                      model, **settings), derivatives


def test_the_plan_starts_on_the_start_state():
    plan, derivatives = _plan()
    path = derivatives[:, :1] + plan.offset_derivatives(np.zeros(1))
    # The model's flat state of the planned path at t = 0 is the rest state: links at
    # q0, springs relaxed, no speed, no current. The solve is linear in each step, so
    # only rounding separates them (rotor angles ~0, currents ~2 A scale).
    np.testing.assert_allclose(desired_state(path[:, 0], plan_model(PAPER_PLANT),
                                             coulomb_eps=None),
                               dynamics.rest_state(TRACKING.q0, PAPER_PLANT),
                               rtol=0, atol=1e-9)


def test_the_plan_ends_on_the_reference_to_its_fifth_derivative():
    plan, _ = _plan()
    for joint in range(2):
        offset = np.polynomial.Polynomial(plan.coefficients[:, joint])  # in s = t / T
        for m in range(6):
            terms = np.polynomial.Polynomial(np.abs(plan.coefficients[:, joint])).deriv(m)
            # Zero at s = 1 up to rounding of the terms that cancel there.
            assert abs(offset.deriv(m)(1.0)) <= 1e-12 * terms(1.0)
    # and the offset's own evaluation is zero from T on
    assert not np.any(plan.offset_derivatives(np.array([plan.duration_s, 5.0])))


def test_after_the_plan_the_voltages_are_the_flatness_ones_to_the_bit():
    plan, derivatives = _plan()
    x0 = TRACKING.initial_state(PAPER_PLANT)
    planned = planned_feedforward_voltages(derivatives, x0, TRACKING.control_period_s,
                                           PAPER_PLANT)
    flat = feedforward_voltages(derivatives, TRACKING.control_period_s, PAPER_PLANT)
    n = int(round(plan.duration_s / TRACKING.control_period_s))
    np.testing.assert_array_equal(planned[n:], flat[n:])
    assert np.max(np.abs(planned[:n] - flat[:n])) > 1.0  # the plan does act


def test_the_plan_is_the_shortest_within_the_budget():
    plan, derivatives = _plan()
    budget = 0.9 * PAPER_PLANT.voltage_limit
    assert plan.peak_voltage_v <= budget
    # Every shorter length of the grid asks more than the budget (brute force): what
    # makes it the shortest.
    from flexjoint_mj.start_plan import _coefficients, _plan_voltages

    x0 = TRACKING.initial_state(PAPER_PLANT)
    offsets = initial_offsets(derivatives[:, 0], x0, plan_model(PAPER_PLANT))
    steps = int(round(plan.duration_s / PLAN_GRID_S))
    for duration in PLAN_GRID_S * np.arange(1, steps):
        trial = StartPlan(duration, _coefficients(offsets, duration), 0.0)
        peak = np.max(np.abs(_plan_voltages(trial, derivatives, 1e-3, plan_model(PAPER_PLANT))))
        assert peak > budget, duration
    # and a larger budget never asks for a longer plan
    wider = plan_start(derivatives, x0, 1e-3, PAPER_PLANT, budget_fraction=1.0)
    assert wider.duration_s <= plan.duration_s


def test_the_planned_voltages_alone_move_the_arm_from_rest_onto_the_reference():
    """Played open loop on the analytic plant without Coulomb friction (the term the plan
    leaves out) from the rest state, the plan's voltages follow the planned path and
    then the reference to <= 1e-4 rad, as the flatness feed-forward does from its
    matching start."""
    scenario = dataclasses.replace(TRACKING, duration_s=2.0)
    plan, derivatives = _plan(scenario, FRICTIONLESS)
    voltages = planned_feedforward_voltages(derivatives, scenario.initial_state(FRICTIONLESS),
                                            scenario.control_period_s, FRICTIONLESS)
    time = np.arange(scenario.n_steps + 1) * scenario.control_period_s
    path = derivatives[0] + plan.offset_derivatives(time)[0]
    plant = AnalyticPlant(FRICTIONLESS)
    plant.reset(scenario.initial_state(FRICTIONLESS))
    worst = 0.0
    for k in range(scenario.n_steps):
        q = plant.step(voltages[k])[0:2]
        worst = max(worst, float(np.max(np.abs(q - path[k + 1]))))
    assert worst <= 1e-4
    assert np.max(np.abs(voltages)) <= 0.9 * PAPER_PLANT.voltage_limit
    # and without a plan the same start sags by centimetres of a radian
    flat = feedforward_voltages(derivatives, scenario.control_period_s, FRICTIONLESS)
    plant.reset(scenario.initial_state(FRICTIONLESS))
    sag = max(float(np.max(np.abs(plant.step(flat[k])[0:2] - derivatives[0, k + 1])))
              for k in range(500))
    assert sag > 100 * worst


def test_from_holding_the_planned_start_is_the_flatness_feedforward():
    holding = dataclasses.replace(TRACKING, start="holding")
    np.testing.assert_allclose(scenario_feedforward("flatness+start", holding, PAPER_PLANT),
                               scenario_feedforward("flatness", holding, PAPER_PLANT),
                               rtol=0, atol=1e-9)


def test_a_start_the_motors_cannot_plan_is_refused_in_one_line():
    far = Scenario("far", "far", q0=(0.0, 0.0),
                   reference=JointReference(ConstantPath(1.5), ConstantPath(-1.5)))
    with pytest.raises(ValueError, match="no planned start within 36 V") as error:
        scenario_feedforward("flatness+start", far, PAPER_PLANT)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="budget_fraction"):
        _plan(budget_fraction=1.5)
    derivatives = TRACKING.reference_derivatives(4)[:, :5]  # 4 ms of samples
    with pytest.raises(ValueError, match="needs at least 0.01 s"):
        plan_start(derivatives, TRACKING.initial_state(PAPER_PLANT), 1e-3, PAPER_PLANT)


def test_the_plan_uses_the_model_not_the_plant():
    """A plant draw changes the run, not the plan: the feed-forward of a study of plant
    error stays the nominal model's."""
    moved = SmoothMovePath((0.5, 2.0), (0.0, 0.3))
    scenario = Scenario("m", "m", reference=JointReference(moved, moved), duration_s=3.0)
    heavier = PAPER_PLANT.replace(m=(1.2, 2.4))
    a = scenario_feedforward("flatness+start", scenario, PAPER_PLANT)
    b = scenario_feedforward("flatness+start", scenario, heavier)
    assert not np.array_equal(a, b)  # the model is what the plan believes in
    assert np.array_equal(a, scenario_feedforward("flatness+start", scenario, PAPER_PLANT))


def test_a_run_shorter_than_its_plan_gets_the_plans_first_periods():
    """The plan does not depend on the run's length: a 0.1 s run (shorter than the
    0.26 s plan) starts with the same voltages as the 10 s run."""
    short = dataclasses.replace(TRACKING, duration_s=0.1)
    long_run = scenario_feedforward("flatness+start", TRACKING, PAPER_PLANT)
    short_run = scenario_feedforward("flatness+start", short, PAPER_PLANT)
    assert short_run.shape == (101, 2)
    np.testing.assert_array_equal(short_run[:100], long_run[:100])
    np.testing.assert_array_equal(short_run[100], short_run[99])  # the record's last row
