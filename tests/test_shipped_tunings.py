"""The shipped deployable tunings: what their files say is re-derived from the files, and
the targets of a deployable controller are measured on them (never copied)."""

import json
import pathlib

import numpy as np
import pytest

from flexjoint_mj.acceptance import (
    SENSOR_TARGETS,
    TRACKING_TARGETS,
    setpoint_figures,
    sine_figures,
)
from flexjoint_mj.controllers import TUNED_DIR, shipped_controller
from flexjoint_mj.integral import NO_INTEGRAL
from flexjoint_mj.kinds.files import controller_from_dict, with_feedforward, with_integral
from flexjoint_mj.objectives import DEPLOYABLE_VARIATION_WEIGHT, deployable_objective
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.tuning import objective_terms

KINDS = ("t1", "it2", "pd")
TUNED = sorted(path.relative_to(TUNED_DIR / "deployable")
               for path in (TUNED_DIR / "deployable").rglob("*.json"))
# The files scripts/ship_tunings.py made (best of several seeds at the paper's swarm); the
# others are one tune run each, whose file is what tune wrote (docs/observer.md).
SHIPPED = [path for path in TUNED
           if "shipped" in json.loads((TUNED_DIR / "deployable" / path).read_text())["meta"]]
# The swarm runs IT2 with the exact reducer in place of KM (the kind's fast options):
# the same numbers to rounding, which a 10 s closed loop may grow to about 1e-12.
ROUNDING = 1e-9


def _file(path) -> dict:
    return json.loads((TUNED_DIR / "deployable" / path).read_text())


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p) for p in SHIPPED])
def test_a_shipped_file_is_the_best_of_its_seeds_at_the_papers_swarm(path):
    data = _file(path)
    meta = data["meta"]
    shipped = meta["shipped"]
    costs = shipped["best_costs"]
    assert len(costs) >= 3 and len(shipped["seeds"]) == len(costs)
    # Each seed's gains scored with each feed-forward offered: the lowest selection cost
    # ships (on tracking, of the candidates keeping the voltage budget), and the tuned
    # feed-forward's scores are the swarms' own best costs.
    scored, selection = shipped["feedforward_costs"], shipped["selection_costs"]
    assert list(selection) == list(scored)
    integral = shipped.get("integral")
    gains = [[0.0, 0.0]]
    if integral is None:
        table = np.array([selection[mode] for mode in selection])[..., None]  # (modes, seeds, 1)
        budget = shipped["within_budget"]
        kept = None if budget is None else np.array([budget[mode] for mode in selection])[..., None]
    else:
        # Each candidate also scored with every pair of integral gains tried: the lowest
        # selection cost of those keeping the voltage budget and the nominal accuracy.
        gains = integral["gains_tried"]
        assert gains[0] == [0.0, 0.0]  # the candidates without integral are among them
        table = np.array([integral["selection_costs"][mode] for mode in selection])
        kept = (np.array([integral["within_budget"][mode] for mode in selection])
                & np.array([integral["accurate"][mode] for mode in selection]))
        np.testing.assert_allclose(table[:, :, 0], [selection[m] for m in selection],
                                   rtol=ROUNDING)
    if kept is not None and np.any(kept):
        table = np.where(kept, table, np.inf)
    mode, seed, pair = np.unravel_index(np.argmin(table), table.shape)
    assert shipped["chosen_seed"] == seed == meta["seed"]
    controller = controller_from_dict(data)
    assert controller.feedforward == shipped["feedforward"] == list(selection)[mode]
    assert list(controller.integral_gain) == gains[pair]
    np.testing.assert_allclose(scored[meta["settings"]["feedforward"]], costs, rtol=ROUNDING)
    settings = meta["settings"]
    assert (settings["particles"], settings["iterations"]) == (150, 100)
    assert settings["feedforward"] == "flatness"
    objective = settings["objective"]
    assert (objective if isinstance(objective, str) else objective["name"]) == "deployable"
    cost = meta.get("best_cost_twin", meta.get("best_cost"))
    assert cost == costs[meta["seed"]]  # the file's own swarm cost, its seed's entry


def _objective(settings: dict):
    draws = settings.get("plants", 0) or 0
    weight = settings.get("variation_weight")  # absent: files from before the flag
    return deployable_objective(draws=draws, plant_error=settings.get("plant_error", 0.2),
                                variation_weight=(DEPLOYABLE_VARIATION_WEIGHT if weight is None
                                                  else weight))


@pytest.mark.parametrize("path", sorted(set(TUNED) - set(SHIPPED)),
                         ids=[str(p) for p in sorted(set(TUNED) - set(SHIPPED))])
def test_a_file_tuned_once_has_the_cost_its_controller_gives(path):
    from flexjoint_mj.sensors import SensorSettings

    scenario_name, kind = path.parent.name, path.stem
    meta = _file(path)["meta"]
    settings = meta["settings"]
    assert meta["produced_by"] == "python -m flexjoint_mj.tune"
    sensors = (SensorSettings.from_dict(settings["sensors"]) if "sensors" in settings
               else None)
    terms = objective_terms(shipped_controller(kind, scenario_name), get_scenario(scenario_name),
                            objective=_objective(settings), sensors=sensors)
    assert terms["cost"] == pytest.approx(meta["best_cost_twin"], rel=ROUNDING)
    nominal = terms["scenarios"][scenario_name]["plants"]["nominal"]["mrse"]
    assert nominal == pytest.approx(meta["mrse_twin"], rel=ROUNDING)


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p) for p in SHIPPED])
def test_a_shipped_files_cost_is_what_its_controller_gives(path):
    scenario_name, kind = path.parent.name, path.stem
    meta = _file(path)["meta"]
    settings = meta["settings"]
    # Recomputed from the controller the file holds, with the objective it names.
    draws = settings.get("plants", 0) or 0
    weight = settings.get("variation_weight")  # absent: files from before the flag
    goal = deployable_objective(draws=draws, plant_error=settings.get("plant_error", 0.2),
                                variation_weight=(DEPLOYABLE_VARIATION_WEIGHT if weight is None
                                                  else weight))
    from flexjoint_mj.sensors import SensorSettings

    sensors = (SensorSettings.from_dict(settings["sensors"]) if "sensors" in settings
               else None)
    shipped = shipped_controller(kind, scenario_name)
    # as the swarm ran it: its feed-forward, no integral
    tuned = with_integral(with_feedforward(shipped, settings["feedforward"]), NO_INTEGRAL)
    terms = objective_terms(tuned, get_scenario(scenario_name), objective=goal,
                            sensors=sensors)
    assert terms["cost"] == pytest.approx(meta.get("best_cost_twin", meta.get("best_cost")),
                                          rel=ROUNDING)
    if "mrse_twin" in meta:
        nominal = terms["scenarios"][scenario_name]["plants"]["nominal"]["mrse"]
        assert nominal == pytest.approx(meta["mrse_twin"], rel=ROUNDING)
    # and as it ships, with its own feed-forward
    scored = meta["shipped"]["feedforward_costs"]
    terms = objective_terms(with_integral(shipped, NO_INTEGRAL), get_scenario(scenario_name),
                            objective=goal, sensors=sensors)
    assert terms["cost"] == pytest.approx(scored[shipped.feedforward][meta["seed"]],
                                          rel=ROUNDING)
    # its selection cost: the same objective with the selection's plant draws
    spec = meta["shipped"]["selection_objective"]
    assert spec["robust"] == "mean" and spec["draws"] > 0
    chooser = deployable_objective(draws=spec["draws"], plant_error=spec["plant_error"],
                                   variation_weight=spec["variation_weight"],
                                   robust=spec["robust"])
    assert chooser.to_dict() == spec
    terms = objective_terms(shipped, get_scenario(scenario_name), objective=chooser,
                            sensors=sensors)
    integral = meta["shipped"].get("integral")
    if integral is None:
        selection = meta["shipped"]["selection_costs"][shipped.feedforward][meta["seed"]]
    else:
        pair = integral["gains_tried"].index(list(shipped.integral_gain))
        selection = integral["selection_costs"][shipped.feedforward][meta["seed"]][pair]
    assert terms["cost"] == pytest.approx(selection, rel=ROUNDING)


@pytest.fixture(scope="module")
def paper_setpoint():
    return {kind: setpoint_figures(shipped_controller(kind, tuning="paper")) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_the_deployable_set_point_holds_still_and_keeps_the_papers_accuracy(kind, paper_setpoint):
    figures = setpoint_figures(shipped_controller(kind, "setpoint"))
    # No limit cycle: at most 10 reversals per motor once settled into the 2 % band...
    assert figures["settled_s"] is not None
    assert max(figures["reversals_after_settling_per_motor"]) <= 10
    # ...where a T1 of the paper's procedure (tests/data) reverses hundreds of times.
    if kind == "t1":
        from flexjoint_mj.kinds.files import load_controller

        path = pathlib.Path(__file__).parent / "data" / "limit-cycle-t1.json"
        cycling = setpoint_figures(load_controller(path))
        assert max(cycling["reversals_after_settling_per_motor"]) > 100
    # MRSE within 10 % of the paper procedure's best (a cost that also charges the
    # voltage's variation gives up little accuracy for it).
    assert figures["mrse_rad"] <= 1.10 * paper_setpoint[kind]["mrse_rad"]


# The sine tunings minimise MRSE plus voltage variation over the whole run, with its
# 1 rad initial error; nothing in that cost asks for the last second's accuracy (the
# IT2 seed with the lowest nominal cost ends at 8.5e-4 rad against 5e-4; the one chosen
# with the plant draws at 1e-4). No known miss today; a kind added here is one.
SINE_TAIL_MISSES: set[str] = set()


@pytest.fixture(scope="module")
def sine():
    return {kind: sine_figures(shipped_controller(kind, "sine")) for kind in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_the_deployable_sine_tunings_track_the_sine(kind, sine):
    assert sine[kind]["mrse_rad"] <= 0.05
    assert sine[kind]["saturated_periods_after_settle"] == 0


@pytest.mark.parametrize("kind", [
    pytest.param(kind, marks=pytest.mark.xfail(strict=True, reason="tail accuracy not in the cost"))
    if kind in SINE_TAIL_MISSES else kind for kind in KINDS])
def test_the_deployable_sine_tunings_end_within_5e4_rad(kind, sine):
    assert sine[kind]["mean_error_last_s_rad"] <= 5e-4


@pytest.fixture(scope="module")
def tracking():
    from flexjoint_mj.acceptance import tracking_figures
    from flexjoint_mj.sensors import REALISTIC

    return {kind: tracking_figures(shipped_controller(kind, "tracking"), draws=200,
                                   sensors=REALISTIC)
            for kind in KINDS}


# Known misses, measured (docs/deployable-control.md): none today. With the feed-forward
# fixed at the nominal model, T1 and PD missed the draws' median (8.7e-3 and 8.2e-3 rad
# against 6e-3); with the adaptive feed-forward all three are at 3.4-3.5e-3. A kind
# added to a set here is a miss, tested as one (strict xfail).
ACCURACY_MISSES: set[str] = set()
SENSOR_MISSES: set[str] = set()
DRAW_MISSES: set[str] = set()
UNSEEN_MISSES: set[str] = set()


def _known_miss(kind, misses, reason):
    return (pytest.param(kind, marks=pytest.mark.xfail(strict=True, reason=reason))
            if kind in misses else kind)


@pytest.mark.parametrize("kind", [_known_miss(k, ACCURACY_MISSES, "tracking accuracy")
                                  for k in KINDS])
def test_the_deployable_tracking_tunings_are_accurate_on_mujoco(kind, tracking):
    target = TRACKING_TARGETS
    for loop in (tracking[kind]["mujoco"], tracking[kind]["fine_step"]):  # and 0.1 ms RK4
        assert loop["mrse_rad"] <= target["mrse_rad"]
        assert loop["max_error_after_settle_rad"] <= target["max_error_after_settle_rad"]


@pytest.mark.parametrize("kind", KINDS)
def test_the_deployable_tracking_tunings_are_smooth_and_hang_on_no_rounding(kind, tracking):
    target = TRACKING_TARGETS
    figures = tracking[kind]
    assert figures["holding"]["max_error_rad"] <= target["max_error_after_settle_rad"]
    mujoco = figures["mujoco"]
    assert max(mujoco["reversals_per_motor"]) <= target["reversals_per_motor"]
    assert max(mujoco["total_variation_v_per_motor"]) <= target["total_variation_v_per_motor"]
    assert mujoco["saturated_periods_after_settle"] == 0
    assert figures["mujoco_twin_gap"] <= target["mujoco_twin_gap"]
    assert figures["nudge_spread"] <= target["nudge_spread"]


@pytest.mark.parametrize("kind", [_known_miss(k, SENSOR_MISSES, "through the sensors")
                                  for k in KINDS])
def test_the_deployable_tracking_tunings_keep_their_figures_through_real_sensors(kind, tracking):
    sensed = tracking[kind]["through_sensors"]
    assert sensed["mrse_rad"] <= SENSOR_TARGETS["mrse_rad"]
    assert max(sensed["reversals_per_motor"]) <= SENSOR_TARGETS["reversals_per_motor"]
    assert (max(sensed["total_variation_v_per_motor"])
            <= SENSOR_TARGETS["total_variation_v_per_motor"])


@pytest.mark.parametrize("kind", [_known_miss(k, DRAW_MISSES, "not robust to 20 % error")
                                  for k in KINDS])
def test_the_deployable_tracking_tunings_under_parameter_error(kind, tracking):
    assert tracking[kind]["draws_median_mrse_rad"] <= TRACKING_TARGETS["draws_median_mrse_rad"]


@pytest.mark.parametrize("kind", [_known_miss(k, UNSEEN_MISSES, "unseen references")
                                  for k in KINDS])
def test_the_deployable_tracking_tunings_on_references_they_never_saw(kind, tracking):
    worst = max(r["mrse_rad"] for r in tracking[kind]["references"].values())
    assert worst <= TRACKING_TARGETS["unseen_mrse_rad"]
