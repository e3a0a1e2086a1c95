"""The analysis scripts behind the documented figures: their pieces, and that they run."""

from __future__ import annotations

import dataclasses
import importlib.util
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

from flexjoint_mj import uncertainty
from flexjoint_mj.params import PAPER_PLANT

SCRIPTS = pathlib.Path(__file__).resolve().parents[1] / "scripts"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _changed(plant) -> dict[str, tuple[float, float]]:
    return {field.name: getattr(plant, field.name) for field in dataclasses.fields(plant)
            if getattr(plant, field.name) != getattr(PAPER_PLANT, field.name)}


def test_one_at_a_time_scales_one_constant_of_one_joint_kb_with_km():
    cases = _load("draw_sensitivity").one_at_a_time(0.2)
    assert len(cases) == 4 * len(uncertainty.ALL_BUT_GEOMETRY)  # two joints, two signs
    for label, plant in cases:
        name, joint, factor = re.fullmatch(r"(\w+?)([12]) x([\d.]+)", label).groups()
        joint, factor = int(joint) - 1, float(factor)
        changed = _changed(plant)
        # Kb takes Km's factor, as draw_plants scales them.
        assert set(changed) == ({"Km", "Kb"} if name == "Km" else {name}), label
        for field, pair in changed.items():
            nominal = getattr(PAPER_PLANT, field)
            assert pair[joint] == nominal[joint] * factor and pair[1 - joint] == nominal[1 - joint]


def test_the_offset_share_is_one_for_an_offset_and_near_zero_for_a_sine():
    time_s = np.linspace(0.0, 10.0, 10001)
    after = time_s >= 0.5
    share = _load("draw_sensitivity").offset_share
    offset = np.column_stack([np.full_like(time_s, -2e-3), 1e-4 * np.sin(time_s)])
    assert share(offset, after) == pytest.approx(1.0)  # joint 1, the larger, is constant
    # A whole number of periods after 0.5 s: |mean| / mean|.| of a sine is 0 (to the
    # sampling's 1e-3), whichever joint is larger.
    swing = np.column_stack([1e-4 * np.ones_like(time_s),
                             3e-3 * np.sin(2 * np.pi * (time_s - 0.5) / 0.95)])
    assert share(swing, after) < 1e-3


def test_draw_sensitivity_runs_and_prints_each_kinds_ranking():
    done = subprocess.run([sys.executable, str(SCRIPTS / "draw_sensitivity.py"), "--kinds",
                           "pd", "--draws", "4", "--top", "3"],
                          capture_output=True, text=True, check=True, timeout=300)
    lines = done.stdout.strip().splitlines()
    assert lines[1].startswith("pd: nominal MRSE") and len(lines) == 5
    assert all("offset share" in line for line in lines[2:])


def test_the_targets_table_prints_lists_of_counts():
    short = _load("deployable_targets")._short
    assert short([2, 4]) == "[2, 4]" and short([86.81, 79.2]) == "[86.8, 79.2]"
    assert short(0.0016941) == "0.00169" and short(3) == "3"


def test_the_frontier_limits_keep_the_margin_below_every_target():
    frontier = _load("draws_frontier")
    from flexjoint_mj.acceptance import SENSOR_TARGETS, TRACKING_TARGETS

    bounds = frontier.limits()
    keep = 1.0 - frontier.MARGIN
    assert bounds["mrse"] == keep * TRACKING_TARGETS["mrse_rad"]
    assert bounds["after"] == bounds["holding"] == keep * 5e-3
    assert bounds["variation"] == keep * 300.0 and bounds["sensed_variation"] == keep * 400.0
    assert bounds["sensed_mrse"] == keep * SENSOR_TARGETS["mrse_rad"]
    # Counts are whole: their targets stand as they are; no saturated period at all.
    assert bounds["reversals"] == 10 and bounds["sensed_reversals"] == 15
    assert bounds["saturated"] < 1


def test_the_frontier_cost_is_the_median_plus_the_penalty_on_each_excess():
    frontier = _load("draws_frontier")
    bounds = {"mrse": 2e-3, "variation": 300.0}
    figures = {"median": np.array([6e-3, 6e-3, 6e-3, 6e-3]),
               "mrse": np.array([1e-3, 2.2e-3, 2.2e-3, 1e-3]),
               "variation": np.array([300.0, 300.0, 330.0, 100.0]),
               "failed": np.array([False, False, False, True])}
    cost = frontier.cost(figures, bounds)
    # Within every limit (one exactly at it): the median alone. 10 % over one limit:
    # 0.05 rad x 0.1 more; 10 % over both: twice that. A failed run: 1 rad.
    assert cost[0] == 6e-3
    assert cost[1] == pytest.approx(6e-3 + 0.05 * 0.1, rel=1e-12)
    assert cost[2] == pytest.approx(6e-3 + 2 * 0.05 * 0.1, rel=1e-12)
    assert cost[3] == 1.0


def test_the_frontier_searches_start_from_the_shipped_tuning():
    frontier = _load("draws_frontier")
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.twin import ControllerBatch

    for kind, search in (("pd", "scales"), ("t1", "scales"), ("t1", "full")):
        space = frontier.Search(kind, search, draws=1, draw_seed=7, width=0.1)
        shipped = ControllerBatch.from_controllers([shipped_controller(kind, "tracking")])
        vectors, gains = space.decode(space.start[None])
        np.testing.assert_allclose(vectors[0], shipped.vectors[0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(gains[0], shipped.integral_gains[0], rtol=1e-12)
        assert np.all(space.lower <= space.start) and np.all(space.start <= space.upper)
    # A scale coordinate multiplies its own gain by 10**x and nothing else.
    space = frontier.Search("t1", "scales", draws=1, draw_seed=7)
    x = space.start.copy()
    x[0] = np.log10(2.0)
    doubled, _ = space.decode(x[None])
    base, _ = space.decode(space.start[None])
    changed = np.flatnonzero(doubled[0] != base[0])
    assert changed.tolist() == [space.scales[0]]
    assert doubled[0, changed[0]] == pytest.approx(2.0 * base[0, changed[0]], rel=1e-12)


def test_the_frontier_figures_agree_with_the_acceptance_figures_of_the_same_controller():
    frontier = _load("draws_frontier")
    from flexjoint_mj.acceptance import _run, loop_figures
    from flexjoint_mj.controllers import shipped_controller
    from flexjoint_mj.kinds.files import with_feedforward
    from flexjoint_mj.scenarios import get_scenario, with_start

    space = frontier.Search("pd", "scales", draws=3, draw_seed=7)
    figures = space.figures(space.start[None])
    # the search's feed-forward, fixed (the shipped file's may be adaptive)
    controller = with_feedforward(shipped_controller("pd", "tracking"), "flatness+start")
    tracking = get_scenario("tracking")
    # The acceptance module's own figures of the twin runs (a separate code path). The
    # search's gains come back through 10**log10(.), a few ulp from the file's; this
    # loop moves by 8e-9 for a 1e-9 nudge of the plant, so 1e-9 allows that and no more.
    nominal = loop_figures(_run(controller, tracking), 0)
    holding = loop_figures(_run(controller, with_start(tracking, "holding")), 0)
    close = dict(rel=1e-9, abs=0.0)
    assert figures["mrse"][0] == pytest.approx(nominal["mrse_rad"], **close)
    assert figures["after"][0] == pytest.approx(nominal["max_error_after_settle_rad"], **close)
    assert figures["saturated"][0] == nominal["saturated_periods_after_settle"]
    assert figures["reversals"][0] == max(nominal["reversals_per_motor"])
    assert figures["variation"][0] == pytest.approx(
        max(nominal["total_variation_v_per_motor"]), **close)
    assert figures["holding"][0] == pytest.approx(holding["max_error_rad"], **close)
    _, plants = uncertainty.draw_plants(3, 0.2, 7, PAPER_PLANT, uncertainty.ALL_BUT_GEOMETRY)
    drawn = _run(controller, tracking, params=list(plants), count=3, record=False)
    assert figures["median"][0] == pytest.approx(np.median(drawn.mrse), **close)


@pytest.mark.parametrize("flags", [["--width", "0"], ["--width", "1.5"], ["--draws", "0"]])
def test_the_frontier_refuses_bad_input_in_one_line_before_any_run(flags, capsys, monkeypatch):
    frontier = _load("draws_frontier")

    def no_run(*args, **kwargs):
        raise AssertionError("a search started on bad input")

    monkeypatch.setattr(frontier, "search", no_run)
    assert frontier.main(flags) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert captured.err.startswith("draws_frontier: ")
