"""Tuning objectives: the aggregation, exact caps, and the terms the tune command reports."""

import dataclasses
import pathlib

import numpy as np
import pytest

from flexjoint_mj.objectives import (
    DEPLOYABLE_VARIATION_WEIGHT,
    Objective,
    deployable_objective,
    objective,
    paper_objective,
)
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario, with_duration
from flexjoint_mj.search_space import search_space
from flexjoint_mj.tuning import make_objective, objective_terms, tune_controller
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants, nudge_plant


def test_aggregation_worst_or_mean_over_draws_then_weighted_over_scenarios():
    costs = np.array([[1.0, 3.0, 5.0, 7.0],   # group {1, 3}: worst 3; draws 5, 7
                      [2.0, 1.0, 0.0, 0.0]])  # group {2, 1}: worst 2
    worst = Objective("deployable", nudges=({"K": 1.0 + 1e-7},), draws=2)
    mean = Objective("deployable", nudges=({"K": 1.0 + 1e-7},), draws=2, robust="mean")
    np.testing.assert_array_equal(worst.aggregate(costs), [7.0, 2.0])
    np.testing.assert_array_equal(mean.aggregate(costs), [(3.0 + 5.0 + 7.0) / 3, 2.0 / 3])
    assert paper_objective().aggregate(np.array([[0.5], [0.25]])).tolist() == [0.5, 0.25]
    two = np.stack([costs, costs[:, ::-1]], axis=1)  # (P, scenarios, plants)
    np.testing.assert_array_equal(worst.cost(two), [7.0, 2.0])  # mean of equal worsts
    weighted = Objective("deployable", nudges=({"K": 1.0 + 1e-7},), draws=2, robust="mean",
                         scenario_weights=(1.0, 0.1))
    # Scenario 2 (reversed rows): group {7, 5} worst 7, draws 3, 1; {0, 0} worst 0, 1, 2.
    np.testing.assert_allclose(weighted.cost(two), [(3 + 5 + 7) / 3 + 0.1 * (7 + 3 + 1) / 3,
                                                    2 / 3 + 0.1 * (0 + 1 + 2) / 3], rtol=1e-15)
    with pytest.raises(ValueError, match="2 scenario weights for 3 scenarios"):
        weighted.weights(3)


@pytest.mark.parametrize("robust", ["worst", "mean"])
def test_run_cap_is_exactly_where_the_particle_stops_being_able_to_beat_its_best(robust):
    """Brute force against the definition: with the runs done known (the others 0, a
    lower bound), a run's cost ``c`` leaves J at or below the best iff ``c <= cap``.
    Checked just inside and outside the cap (the cap's own margin is 1e-12 of the
    magnitudes, so 1e-9 relative steps are far outside it)."""
    goal = Objective("deployable", nudges=({"K": 1.0 + 1e-7},), draws=3, robust=robust,
                     scenario_weights=(1.0, 0.3))
    rng = np.random.default_rng(3)
    for _ in range(200):
        known = rng.uniform(0.0, 1.0, size=(1, 2, 5))
        s, g = int(rng.integers(2)), int(rng.integers(5))
        # Runs after (s, g) in the evaluation order are not done yet.
        order = [(a, b) for a in range(2) for b in range(5)]
        for a, b in order[order.index((s, g)):]:
            known[0, a, b] = 0.0
        best = goal.cost(known) + rng.uniform(0.0, 1.0, size=1)
        cap = goal.run_cap(known, s, g, best)[0]
        assert cap >= 0.0

        def total(c, known=known, s=s, g=g):
            trial = known.copy()
            trial[0, s, g] = c
            return goal.cost(trial)[0]

        assert total(cap * (1 - 1e-9)) <= best[0]
        assert total(cap * (1 + 1e-9) + 1e-12) > best[0]
    # Runs already above the best: no room, the particle stops.
    known = np.zeros((1, 2, 5))
    known[0, 0, 0] = 5.0  # J >= 5 / 4 (mean) or 5 (worst), above the best of 1
    assert goal.run_cap(known, 0, 1, np.array([1.0]))[0] < 0.0


def test_plants_are_nominal_nudges_then_draws():
    goal = deployable_objective(draws=3, plant_error=0.1)
    plants = goal.plants(PAPER_PLANT)
    assert len(plants) == 5 and plants[0] is PAPER_PLANT
    assert plants[1] == nudge_plant(PAPER_PLANT, {"K": 1.0 + 1e-7})
    assert plants[1].K == (500.0 * (1.0 + 1e-7),) * 2
    _, drawn = draw_plants(3, 0.1, goal.draw_seed, PAPER_PLANT, ALL_BUT_GEOMETRY)
    assert plants[2:] == drawn
    # Lengths and gear ratios are what a builder knows: never drawn.
    for plant in drawn:
        assert plant.l == PAPER_PLANT.l and plant.lc == PAPER_PLANT.lc
        assert plant.r == PAPER_PLANT.r and plant.Kb == plant.Km
        assert plant.K != PAPER_PLANT.K and plant.c != PAPER_PLANT.c


def test_objectives_by_name_and_refusals():
    assert objective("paper") == paper_objective()
    deployable = objective("deployable", draws=4)
    assert deployable.variation_weight == DEPLOYABLE_VARIATION_WEIGHT and deployable.draws == 4
    with pytest.raises(ValueError, match="draws need --objective deployable"):
        objective("paper", draws=2)
    with pytest.raises(ValueError, match="choose one of paper, deployable"):
        objective("wishful")
    with pytest.raises(ValueError, match="variation_weight"):
        Objective("x", variation_weight=-1.0)


@pytest.mark.parametrize("goal", [
    deployable_objective(),
    deployable_objective(draws=2, plant_error=0.2),
    deployable_objective(draws=2, plant_error=0.2, robust="mean", scenario_weights=(1.0, 0.1)),
], ids=["nudge", "nudge+draws worst", "nudge+draws mean weighted"])
def test_capped_swarm_moves_exactly_as_with_full_runs(goal):
    """Plant by plant with exact caps, the swarm sees what full runs show it, and cuts."""
    scenarios = (with_duration(get_scenario("tracking"), 1.5),
                 with_duration(get_scenario("setpoint"), 1.0))
    settings = dict(particles=8, iterations=5, seed=11, objective=goal, feedforward="flatness",
                    options={"gravity_compensation": False})
    seen = {True: [], False: []}
    results = {bounded: tune_controller("pd", scenarios, bounded=bounded,
                                        callback=lambda r, b=bounded: seen[b].append(r),
                                        **settings)
               for bounded in (True, False)}
    assert np.array_equal(results[True].point, results[False].point)
    assert np.array_equal(results[True].pso.history, results[False].pso.history)
    cut = any(b.mean_cost < f.mean_cost for b, f in zip(seen[True], seen[False], strict=True))
    assert cut, "the caps must have cut some runs"


def test_reported_terms_are_the_swarms_cost():
    scenarios = (with_duration(get_scenario("tracking"), 1.0),
                 with_duration(get_scenario("sine"), 1.0))
    goal = deployable_objective(draws=1)
    space = search_space("t1")
    point = np.random.default_rng(5).uniform(size=(1, space.dims))
    cost = make_objective(space, scenarios, objective=goal, feedforward="flatness")(point)
    outcome = tune_controller("t1", scenarios, particles=1, iterations=1, seed=0,
                              objective=goal, feedforward="flatness")
    terms = objective_terms(outcome.controller, scenarios, objective=goal)
    # The same runs through the same twin: the swarm's cost and the written controller's.
    assert terms["cost"] == pytest.approx(float(outcome.pso.fun), rel=0, abs=0)
    assert set(terms["scenarios"]) == {"tracking", "sine"}
    plants = terms["scenarios"]["tracking"]["plants"]
    assert list(plants) == ["nominal", "nudge 1", "draw 1"]
    nominal = plants["nominal"]
    expected = nominal["mrse"] + goal.variation_weight * sum(nominal["total_variation"]) / 1001
    assert nominal["cost"] == pytest.approx(expected, rel=1e-12)
    assert np.isfinite(cost).all()


def test_the_deployable_objective_ranks_a_chaotic_paper_pick_below_a_stable_loop():
    """A loop whose MRSE is rounding luck loses to a stable one under the deployable cost.

    The fixture is the IT2 controller that the paper's procedure (MRSE alone) picked on
    the tracking scenario with the first releases' 0.5 ms RK4 (its ``meta`` says how):
    the swarm's machine scored it 0.0089 rad, far better than the paper procedure's
    stable PD. That figure belongs to the machine, not to the controller: another CPU,
    libm or numpy build changes the last bits of a run, and this loop grows them into
    tenths of a radian (0.16 rad on an AMD EPYC with the same packages). So nothing
    here pins a figure of the chaotic loop; the test checks what holds on any machine:
    its figure scatters under physically identical plants while the stable loop's does
    not, and the deployable cost ranks the stable loop first.
    """
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.kinds.files import load_controller
    from flexjoint_mj.objectives import paper_objective

    scenario = get_scenario("tracking")
    path = pathlib.Path(__file__).parent / "data" / "chaotic-it2-tracking.json"
    chaotic = load_controller(path)
    stable = shipped_controller("pd", tuning="paper")
    rk4 = {"integrator": "rk4"}  # the integration it was tuned with

    def mrse(controller, params=None):
        terms = objective_terms(controller, scenario, objective=paper_objective(),
                                params=params, **rk4)
        return terms["scenarios"]["tracking"]["plants"]["nominal"]["mrse"]

    def nudged(controller):
        # Stiffness changed by parts in 1e9: the same arm to any measurement.
        return np.array([mrse(controller, dataclasses.replace(
            PAPER_PLANT, K=tuple(k * (1.0 + i * 1e-9) for k in PAPER_PLANT.K)))
            for i in range(6)])

    chaotic_nudged, stable_nudged = nudged(chaotic), nudged(stable)
    # The chaotic loop's figure is a draw from its attractor: measured here, six nudges
    # span 0.15-0.30 rad (max/min 2.0). A spread above 10 % is what rounding luck looks
    # like; six draws of a loop with that scatter all within 10 % would be a different,
    # non-chaotic loop.
    assert chaotic_nudged.max() / chaotic_nudged.min() - 1.0 > 0.1
    # RK4's jitter while a link sticks moves even a stable loop by about 0.1 % (measured
    # 0.02 % here): 1 % keeps a stable loop stable on any machine.
    assert stable_nudged.max() / stable_nudged.min() - 1.0 < 0.01
    # The deployable cost (worst of nominal and a nudge, plus voltage variation) ranks
    # the stable loop first (measured 0.33 against 0.069).
    deployable = deployable_objective()
    assert (objective_terms(chaotic, scenario, objective=deployable, **rk4)["cost"]
            > objective_terms(stable, scenario, objective=deployable, **rk4)["cost"])
