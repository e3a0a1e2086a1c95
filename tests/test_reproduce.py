"""The reproduction study: seed statistics, verdict rules, the report's re-derivable numbers,
the ``--quick`` command end to end, and one-line refusals of bad arguments."""

import dataclasses
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest
from scipy import stats

from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.reproduce import claims, experiments, report
from flexjoint_mj.reproduce.claims import NOT_REPRODUCED, PARTLY, REPRODUCED
from flexjoint_mj.reproduce.cli import main as reproduce_main
from flexjoint_mj.reproduce.procedures import PROCEDURE_CLAIMS
from flexjoint_mj.reproduce.settings import (
    QUICK_ITERATIONS,
    QUICK_PARTICLES,
    ROBUST_ITERATIONS,
    ROBUST_PARTICLES,
    STUDY_KINDS,
    Procedure,
    StudySettings,
    TuningSettings,
    full_settings,
    quick_settings,
    study_kind,
)
from flexjoint_mj.reproduce.statistics import compare, summarise
from flexjoint_mj.reproduce.tuning import (
    TuningInterrupted,
    _identity,
    cache_paths,
    shipped_tunings,
    tune_all,
)
from flexjoint_mj.scenario_files import write_scenario_file

ROOT = pathlib.Path(__file__).resolve().parents[1]

# -- statistics --------------------------------------------------------------------------


def test_summary_matches_numpy():
    values = [0.21, 0.19, 0.2, 0.23, 0.18]
    summary = summarise(values)
    assert summary.n == 5 and summary.failed == 0
    # Same arithmetic as numpy's on five numbers: agreement to a few ulps.
    assert summary.mean == pytest.approx(np.mean(values), rel=1e-15)
    assert summary.std == pytest.approx(np.std(values, ddof=1), rel=1e-15)
    assert summary.se == pytest.approx(np.std(values, ddof=1) / math.sqrt(5), rel=1e-15)
    assert (summary.minimum, summary.median, summary.maximum) == (0.18, 0.2, 0.23)


def test_failed_values_count_as_worst():
    summary = summarise([0.2, math.nan, math.inf, 0.1])
    assert summary.failed == 2 and summary.mean == math.inf and math.isnan(summary.std)
    assert summary.centre == summary.median == math.inf  # two of four failed: median inf


def test_welch_p_value_against_the_textbook_formula():
    lower = np.array([0.180, 0.184, 0.179, 0.186, 0.181])
    higher = np.array([0.190, 0.201, 0.188, 0.195, 0.199, 0.192])
    result = compare(lower, higher)
    va, vb = lower.var(ddof=1) / lower.size, higher.var(ddof=1) / higher.size
    t = (higher.mean() - lower.mean()) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (lower.size - 1) + vb**2 / (higher.size - 1))
    expected = 2.0 * stats.t.sf(abs(t), df)
    assert result.test == "welch"
    # Welch-Satterthwaite by hand against scipy's implementation: both are a handful of
    # floating-point operations and the t distribution's survival function, so 1e-10.
    assert result.p_value == pytest.approx(expected, rel=1e-10)
    assert result.sign_right and result.significant
    assert result.difference == pytest.approx(higher.mean() - lower.mean(), rel=1e-14)


@pytest.mark.parametrize("lower, higher, sign_right, significant, test", [
    ([1.0, 1.0, 1.0], [2.0, 2.0, 2.0], True, True, "exact"),
    ([2.0, 2.0], [2.0, 2.0], False, False, "exact"),
    ([1.0, 1.2, 0.9], [1.05, 1.3, 0.95], True, False, "welch"),
    ([1.0, 1.1, 1.2], [0.5, 0.6, 0.55], False, False, "welch"),
    ([0.1, 0.2, 0.15, 0.12, 0.11], [math.inf] * 5, True, True, "mann-whitney"),
    ([math.nan] * 3, [0.1, 0.2, 0.3], False, False, "mann-whitney"),
    ([0.1], [0.2], True, False, "none"),
    ([0.3], [0.2, 0.25], False, False, "none"),
])
def test_compare_outcomes(lower, higher, sign_right, significant, test):
    result = compare(lower, higher)
    assert (result.sign_right, result.significant, result.test) == (
        sign_right, significant, test)


def test_compare_refuses_empty_groups_and_bad_alpha():
    with pytest.raises(ValueError, match="empty"):
        compare([], [1.0])
    with pytest.raises(ValueError, match="significance level"):
        compare([1.0], [2.0], alpha=1.5)


# -- verdict rules on synthetic numbers ------------------------------------------------

AMPS = (0.0, 1.0, 2.0, 4.0)
_SPREAD = np.array([[-2.0], [-1.0], [0.0], [1.0], [2.0]]) * 1e-4  # rad, seed spread


def _seeds(row):
    row = np.asarray(row, dtype=float)
    # A different spread per column, so that differences between columns spread too.
    return row[None, :] + _SPREAD * (1.0 + np.arange(row.size))


@pytest.mark.parametrize("t1, it2, verdict", [
    ((0.19, 0.20, 0.21, 0.24), (0.185, 0.188, 0.19, 0.20), REPRODUCED),
    ((0.19, 0.20, 0.21, 0.24), (0.1901, 0.188, 0.19, 0.20), PARTLY),  # not lower at 0 V
    ((0.19, 0.20, 0.21, 0.24), (0.20, 0.21, 0.22, 0.25), NOT_REPRODUCED),
])
def test_table5_order(t1, it2, verdict):
    claim = claims.judge_table5_order(AMPS, _seeds(t1), _seeds(it2))
    assert claim.verdict == verdict, claim.reason


@pytest.mark.parametrize("t1, it2, verdict", [
    ((0.19, 0.20, 0.21, 0.24), (0.185, 0.188, 0.19, 0.20), REPRODUCED),
    ((0.19, 0.20, 0.20, 0.24), (0.185, 0.188, 0.19, 0.20), PARTLY),  # gap shrinks 1 -> 2 V
    ((0.19, 0.20, 0.21, 0.22), (0.18, 0.19, 0.20, 0.23), NOT_REPRODUCED),
])
def test_gap_growth(t1, it2, verdict):
    claim = claims.judge_gap_growth(AMPS, _seeds(t1), _seeds(it2))
    assert claim.verdict == verdict, claim.reason


@pytest.mark.parametrize("t1, it2, verdict", [
    ((0.19, 0.20, 0.21, 0.24), (0.185, 0.188, 0.19, 0.20), REPRODUCED),  # +26 % vs +8 %
    ((0.19, 0.20, 0.21, 0.24), (0.185, 0.19, 0.20, 0.215), PARTLY),  # +26 % vs +16 %
    ((0.19, 0.20, 0.21, 0.20), (0.185, 0.19, 0.20, 0.215), NOT_REPRODUCED),
])
def test_degradation(t1, it2, verdict):
    claim = claims.judge_degradation(AMPS, _seeds(t1), _seeds(it2))
    assert claim.verdict == verdict, claim.reason


def test_degradation_within_the_spread_is_partly():
    rng = np.random.default_rng(3)
    t1 = np.array([0.19, 0.24]) + rng.normal(0, 0.02, size=(5, 2))
    it2 = np.array([0.19, 0.235]) + rng.normal(0, 0.02, size=(5, 2))
    claim = claims.judge_degradation((0.0, 4.0), t1, it2)
    comparison = claim.numbers["comparison"]
    assert claim.verdict == (PARTLY if comparison["sign_right"] else NOT_REPRODUCED)
    assert not comparison["significant"]


PRESETS = {"table3": {"t1": 1.45, "it2": 1.44}, "table3-inverse-k2": {"t1": 0.25, "it2": 0.35}}


@pytest.mark.parametrize("t1, it2, verdict", [
    ([0.1, 0.11, 0.12], [0.1, 0.12, 0.13], REPRODUCED),
    ([0.1, 0.11, 0.30], [0.1, 0.12, 0.13], PARTLY),  # one T1 seed worse than a preset
    ([1.5, 1.6], [1.5, 1.7], NOT_REPRODUCED),
])
def test_pso_improves(t1, it2, verdict):
    claim = claims.judge_pso_improves(PRESETS, {"t1": t1, "it2": it2})
    assert claim.verdict == verdict, claim.reason


@pytest.mark.parametrize("t1, it2, verdict", [
    ([0.20, 0.201, 0.202, 0.199, 0.2], [0.18, 0.181, 0.182, 0.179, 0.18], REPRODUCED),
    ([0.20, 0.25, 0.15, 0.22, 0.18], [0.19, 0.24, 0.15, 0.21, 0.18], PARTLY),
    ([0.20], [0.19], PARTLY),  # --quick: one seed, no spread
    ([0.18, 0.181, 0.182], [0.20, 0.201, 0.202], NOT_REPRODUCED),
])
def test_pso_it2_below_t1(t1, it2, verdict):
    claim = claims.judge_pso_it2_below_t1(t1, it2)
    assert claim.verdict == verdict, claim.reason


@pytest.mark.parametrize("literal, alternative, verdict", [
    ((1.45, 1.40), (0.25, 0.35), REPRODUCED),
    ((1.45, 1.4499), (0.35, 0.25), PARTLY),  # 0.007 % lower is no better
    ((1.40, 1.45), (0.25, 0.35), NOT_REPRODUCED),
])
def test_sim1_it2_better(literal, alternative, verdict):
    mrse = {"table3": dict(zip(("t1", "it2"), literal, strict=True)),
            "table3-inverse-k2": dict(zip(("t1", "it2"), alternative, strict=True))}
    assert claims.judge_sim1_it2_better(mrse).verdict == verdict


def _per_reading(literal, alternative):
    return {"table3": {"t1": literal[0], "it2": literal[1]},
            "table3-inverse-k2": {"t1": alternative[0], "it2": alternative[1]}}


@pytest.mark.parametrize("overshoot, steady, verdict", [
    (_per_reading(([5, 2], [3, 0]), ([0, 0], [0, 0])),
     _per_reading(([1e-4, 1e-4], [2e-4, 0]), ([0.05, 0.05], [0.05, 0.05])), REPRODUCED),
    (_per_reading(([0, 0], [0, 0]), ([5, 5], [5, 5])),
     _per_reading(([0.1, 0.1], [0.1, 0.1]), ([1e-4, 1e-4], [1e-4, 1e-4])), PARTLY),
    (_per_reading(([5, 0], [0, 0]), ([0, 0], [0, 0])),
     _per_reading(([1e-4, 1e-4], [1e-4, 1e-4]), ([0.1, 0.1], [0.1, 0.1])), PARTLY),
    (_per_reading(([0, 0], [0, 0]), ([0, 0], [0, 0])),
     _per_reading(([1e-4, 1e-4], [1e-4, 1e-4]), ([0.1, 0.1], [0.1, 0.1])), NOT_REPRODUCED),
    (_per_reading(([math.nan] * 2, [5, 5]), ([0, 0], [0, 0])),  # a failed run never counts
     _per_reading(([math.nan] * 2, [1e-4, 1e-4]), ([0.1, 0.1], [0.1, 0.1])), PARTLY),
])
def test_sim1_shape(overshoot, steady, verdict):
    claim = claims.judge_sim1_shape(overshoot, steady)
    assert claim.verdict == verdict, claim.reason


@pytest.mark.parametrize("errors, verdict", [
    (_per_reading(([0.03, 0.015], [0.02, 0.04]), ([0.2, 0.2], [0.2, 0.2])), REPRODUCED),
    (_per_reading(([0.3, 0.3], [0.3, 0.3]), ([0.02, 0.02], [0.02, 0.02])), PARTLY),
    (_per_reading(([0.3, 0.02], [0.3, 0.3]), ([0.3, 0.3], [0.3, 0.3])), PARTLY),
    (_per_reading(([0.3, 0.009], [0.3, 0.3]), ([0.3, 0.3], [0.3, 0.3])), NOT_REPRODUCED),
])
def test_sim2_error_size(errors, verdict):
    # 0.009 / 0.02 = 0.45 is outside the factor of 2; 0.015 / 0.02 = 0.75 is inside.
    assert claims.judge_sim2_error_size(errors).verdict == verdict


@pytest.mark.parametrize("peak, changes, verdict", [
    (_per_reading(([20, 30], [25, 35]), ([40, 40], [40, 40])),
     _per_reading(([0, 0], [0, 0]), ([9, 9], [9, 9])), REPRODUCED),
    (_per_reading(([40, 40], [40, 40]), ([20, 30], [25, 35])),
     _per_reading(([9, 9], [9, 9]), ([0, 0], [0, 0])), PARTLY),
    (_per_reading(([20, 30], [40, 40]), ([40, 40], [40, 40])),
     _per_reading(([0, 0], [0, 0]), ([9, 9], [9, 9])), PARTLY),
    (_per_reading(([20, 30], [25, 35]), ([40, 40], [40, 40])),
     _per_reading(([1, 0], [0, 2]), ([9, 9], [9, 9])), NOT_REPRODUCED),
])
def test_sim2_voltages(peak, changes, verdict):
    assert claims.judge_sim2_voltages(peak, changes, 40.0).verdict == verdict


@pytest.mark.parametrize("t1, it2, verdict", [
    ([[7e-3, 8e-3], [6e-3, 9e-3]], [[6e-3, 8e-3], [5e-3, 7e-3]], REPRODUCED),
    ([[7e-4, 8e-4], [6e-4, 9e-4]], [[6e-3, 8e-3], [5e-3, 7e-3]], PARTLY),
    ([[7e-4, 8e-4], [6e-4, 9e-4]], [[6e-2, 8e-2], [5e-2, 7e-2]], NOT_REPRODUCED),
])
def test_tuned_tracking_size(t1, it2, verdict):
    claim = claims.judge_tuned_tracking_size({"t1": t1, "it2": it2})
    assert claim.verdict == verdict, claim.reason


def _delay_data(t1, it2):
    return {"t1": _seeds(t1), "it2": _seeds(it2)}


@pytest.mark.parametrize("overshoot, oscillation, verdict", [
    (_delay_data((20, 30), (10, 15)), _delay_data((12, 20), (6, 9)), REPRODUCED),
    (_delay_data((20, 30), (25, 35)), _delay_data((12, 20), (10, 25)), PARTLY),
    (_delay_data((20, 30), (25, 35)), _delay_data((12, 20), (14, 22)), NOT_REPRODUCED),
])
def test_delay(overshoot, oscillation, verdict):
    claim = claims.judge_delay((0.2, 0.3), overshoot, oscillation)
    assert claim.verdict == verdict, claim.reason


def test_failed_it2_runs_under_delay_count_against_it2():
    overshoot = {"t1": _seeds((20, 30)), "it2": np.full((5, 2), math.nan)}
    oscillation = {"t1": _seeds((12, 20)), "it2": np.full((5, 2), math.nan)}
    assert claims.judge_delay((0.2, 0.3), overshoot, oscillation).verdict == NOT_REPRODUCED


def _draws(centres, draws=40, failed=0):
    """Monte-Carlo MRSE (seeds, draws): each seed's draws within ±30 % of its centre."""
    rng = np.random.default_rng(11)
    values = np.asarray(centres, dtype=float)[:, None] * (
        1.0 + rng.uniform(-0.3, 0.3, size=(len(centres), draws)))
    values[:, :failed] = np.inf  # failed runs
    return values


@pytest.mark.parametrize("t1, it2, verdict", [
    # Every IT2 seed's median clearly below every T1 seed's: beyond the seed spread.
    ((0.10, 0.11, 0.105, 0.102, 0.108), (0.06, 0.061, 0.062, 0.059, 0.06), REPRODUCED),
    # Lower on average, but one IT2 seed as bad as T1's: within the spread.
    ((0.10, 0.11, 0.105, 0.102, 0.108), (0.06, 0.11, 0.10, 0.059, 0.105), PARTLY),
    ((0.10,), (0.09,), PARTLY),  # --quick: one seed, no spread, no test
    ((0.06, 0.061, 0.062), (0.10, 0.11, 0.105), NOT_REPRODUCED),
])
def test_parameter_error(t1, it2, verdict):
    claim = claims.judge_parameter_error(_draws(t1), _draws(it2), spread=0.2)
    assert claim.verdict == verdict, claim.reason
    assert claim.key == "param_error_it2_below_t1" and "±20 %" in claim.claim
    # The per-seed medians the rule judged are those of the report's helper.
    from flexjoint_mj.reproduce.report.analysis import seed_medians

    assert claim.numbers["seed_medians"]["it2"] == pytest.approx(
        seed_medians(_draws(it2)).tolist(), rel=0.0)


def test_parameter_error_counts_failed_draws_as_worst():
    # Half of IT2's draws fail: its per-seed medians are +inf, worse than any T1 seed.
    it2 = _draws((0.01, 0.011, 0.012), failed=25)
    claim = claims.judge_parameter_error(_draws((0.1, 0.11, 0.12)), it2, spread=0.2)
    assert claim.verdict == NOT_REPRODUCED, claim.reason
    # A few failures leave the median finite: the rule still sees IT2 lower.
    it2 = _draws((0.01, 0.011, 0.012), failed=3)
    claim = claims.judge_parameter_error(_draws((0.1, 0.11, 0.12)), it2, spread=0.2)
    assert claim.verdict == REPRODUCED, claim.reason


def test_parameter_error_refuses_other_shapes():
    with pytest.raises(ValueError, match="same draws"):
        claims.judge_parameter_error(np.ones((3, 20)), np.ones((3, 21)), spread=0.2)
    with pytest.raises(ValueError, match="same draws"):
        claims.judge_parameter_error(np.ones(20), np.ones(20), spread=0.2)


def test_rules_refuse_malformed_input():
    with pytest.raises(ValueError, match="increasing"):
        claims.judge_table5_order((0.0, 0.0), [[1, 2]], [[1, 2]])
    with pytest.raises(ValueError, match="one row per seed"):
        claims.judge_table5_order(AMPS, [[1, 2]], [[1, 2]])
    with pytest.raises(ValueError, match="reading"):
        claims.judge_sim1_it2_better({"table3": {"t1": 1.0, "it2": 0.9}})
    with pytest.raises(ValueError, match="verdict"):
        claims.Claim("k", "c", "s", "p", "o", "maybe", "r", {})


# -- tunings cache ---------------------------------------------------------------------

TINY = TuningSettings(seeds=1, particles=4, iterations=3)
PD = (study_kind("pd"),)


def test_a_finished_tuning_is_cached_and_reused(tmp_path):
    events = []
    first = tune_all(TINY, tmp_path, kinds=PD, on_start=lambda k, s, how: events.append(how))
    again = tune_all(TINY, tmp_path, kinds=PD, on_start=lambda k, s, how: events.append(how))
    assert events == ["new", "cache"]
    one, two = first["pd"][0], again["pd"][0]
    assert two.source == "cache" and two.seed == 0
    # The file keeps the controller and the swarm's record exactly (JSON floats round-trip).
    assert np.array_equal(one.controller.to_vector(), two.controller.to_vector())
    assert two.cost == one.cost and np.array_equal(two.history, one.history)
    assert two.evaluations == TINY.particles * TINY.iterations


def test_a_cache_of_other_settings_is_refused(tmp_path):
    tune_all(TINY, tmp_path, kinds=PD)
    with pytest.raises(ValueError, match="other settings"):
        tune_all(TuningSettings(seeds=1, particles=4, iterations=4), tmp_path, kinds=PD)


DEPLOYABLE_TINY = TuningSettings(seeds=1, particles=4, iterations=3, objective="deployable",
                                 feedforward="flatness")


def test_a_cache_of_the_other_procedure_is_refused(tmp_path):
    # Same kind, seed, swarm and scenario: only the objective and the feed-forward differ.
    tune_all(TINY, tmp_path, kinds=PD)
    with pytest.raises(ValueError, match=r"other settings \(feedforward, objective differ\)"):
        tune_all(DEPLOYABLE_TINY, tmp_path, kinds=PD)
    deployable = tmp_path / "deployable"
    tune_all(DEPLOYABLE_TINY, deployable, kinds=PD)
    with pytest.raises(ValueError, match=r"other settings \(feedforward, objective differ\)"):
        tune_all(TINY, deployable, kinds=PD)
    # Draws are part of the objective: the procedure on plant draws is another cache too.
    with pytest.raises(ValueError, match=r"other settings \(objective differ"):
        tune_all(TuningSettings(seeds=1, particles=4, iterations=3, objective="deployable",
                                feedforward="flatness", draws=2), deployable, kinds=PD)


def test_a_checkpoint_of_the_other_procedure_is_refused(tmp_path):
    with pytest.raises(TuningInterrupted):
        tune_all(TINY, tmp_path, kinds=PD, should_stop=lambda: True)
    assert cache_paths(tmp_path, PD[0], 0)["checkpoint"].exists()
    with pytest.raises(ValueError, match="checkpoint"):
        tune_all(DEPLOYABLE_TINY, tmp_path, kinds=PD)


def test_a_deployable_tuning_carries_its_feed_forward(tmp_path):
    tuning = tune_all(DEPLOYABLE_TINY, tmp_path, kinds=PD)["pd"][0]
    assert tuning.controller.feedforward == "flatness"
    again = tune_all(DEPLOYABLE_TINY, tmp_path, kinds=PD)["pd"][0]
    assert again.source == "cache" and again.controller.feedforward == "flatness"
    assert np.array_equal(again.controller.to_vector(), tuning.controller.to_vector())


def test_settings_of_the_procedures_refuse_inconsistent_choices():
    with pytest.raises(ValueError, match="plant draws"):
        TuningSettings(objective="paper", draws=2)
    with pytest.raises(ValueError, match="objective"):
        TuningSettings(objective="mrse")
    with pytest.raises(ValueError, match="gravity voltage twice"):
        Procedure("deployable", "d", ("pd-gravity",), DEPLOYABLE_TINY)
    with pytest.raises(ValueError, match="Procedure.name"):
        Procedure("paper", "p", ("t1",), DEPLOYABLE_TINY)


def test_an_interrupted_tuning_resumes_to_the_uninterrupted_result(tmp_path):
    whole = tune_all(TINY, tmp_path / "whole", kinds=PD)["pd"][0]
    folder = tmp_path / "split"
    with pytest.raises(TuningInterrupted) as stopped:
        tune_all(TINY, folder, kinds=PD, should_stop=lambda: True)
    assert stopped.value.iteration == 1
    paths = cache_paths(folder, PD[0], 0)
    assert paths["checkpoint"].exists() and not paths["result"].exists()
    events = []
    resumed = tune_all(TINY, folder, kinds=PD, on_start=lambda k, s, how: events.append(how))
    assert events == ["resume"]
    # pso.minimize resumes bit for bit, so the tuned gains and cost are identical.
    assert np.array_equal(resumed["pd"][0].controller.to_vector(), whole.controller.to_vector())
    assert resumed["pd"][0].cost == whole.cost


# -- --feedforward ------------------------------------------------------------------------


def _cli_settings(*flags):
    from flexjoint_mj.reproduce import cli

    return cli._settings(cli.build_parser().parse_args(list(flags)))


def _identities(settings):
    """Every tuning's cache identity, seed 0, by procedure and kind (the paper's included)."""
    procedures = {"paper": (settings.tuning, settings.paper_kinds())}
    procedures.update((p.name, (p.tuning, p.study_kinds())) for p in settings.procedures)
    return {(name, kind.name): _identity(kind, 0, tuning)
            for name, (tuning, kinds) in procedures.items() for kind in kinds}


# The identity's keys as cached tunings record them: the flag adds none.
IDENTITY_KEYS = {"kind", "controller", "options", "seed", "objective", "feedforward", "scenario",
                 "duration_s", "start", "particles", "iterations", "c1", "c2", "plant_params",
                 "integrator", "search_space"}


@pytest.mark.parametrize("quick", [False, True])
def test_without_feedforward_every_procedure_keeps_its_own(quick):
    settings = _cli_settings(*(["--quick"] if quick else []))
    assert settings == (quick_settings() if quick else full_settings())
    assert settings.feedforward_override is None
    assert settings.to_dict()["feedforward_override"] is None
    assert settings.paper_feedforward == "none" and settings.paper_kinds() == STUDY_KINDS
    # Each procedure's tuning settings, written out as they were before the flag existed.
    assert settings.tuning == TuningSettings(seeds=5)
    seeds, robust_seeds = (1, 1) if quick else (5, 3)
    swarm = (QUICK_PARTICLES, QUICK_ITERATIONS) if quick else (150, 100)
    robust_swarm = (QUICK_PARTICLES, QUICK_ITERATIONS) if quick else (ROBUST_PARTICLES,
                                                                      ROBUST_ITERATIONS)
    deployable = TuningSettings(seeds=seeds, particles=swarm[0], iterations=swarm[1],
                                objective="deployable", feedforward="flatness")
    matched = TuningSettings(seeds=robust_seeds, particles=robust_swarm[0],
                             iterations=robust_swarm[1], objective="deployable",
                             feedforward="flatness")
    assert [(p.name, p.kinds, p.tuning) for p in settings.procedures] == [
        ("deployable", ("t1", "it2", "pd"), deployable), ("matched", ("t1", "it2"), matched),
        ("robust", ("t1", "it2"), dataclasses.replace(matched, draws=4))]
    assert settings.procedures[0].title == ("deployable (MRSE + voltage variation, nudge, "
                                            "feed-forward)")
    # So the cache keys are those of before: the same keys, the same values.
    identities = _identities(settings)
    assert all(set(identity) == IDENTITY_KEYS for identity in identities.values())
    assert identities == _identities(StudySettings(
        tuning=TuningSettings(seeds=5), procedures=(
            Procedure("deployable", "d", ("t1", "it2", "pd"), deployable),
            Procedure("matched", "m", ("t1", "it2"), matched),
            Procedure("robust", "r", ("t1", "it2"), dataclasses.replace(matched, draws=4)))))
    assert identities["paper", "pd-gravity"]["feedforward"] == "none"
    assert identities["deployable", "pd"]["feedforward"] == "flatness"


@pytest.mark.parametrize("quick", [False, True])
@pytest.mark.parametrize("mode", ["none", "flatness"])
def test_feedforward_overrides_every_procedure_and_its_cache_key(mode, quick):
    quick_flag = ["--quick"] if quick else []
    default = _cli_settings(*quick_flag)
    settings = _cli_settings(*quick_flag, "--feedforward", mode)
    assert settings == (quick_settings if quick else full_settings)(feedforward=mode)
    assert settings.feedforward_override == mode == settings.paper_feedforward
    assert settings.to_dict()["feedforward_override"] == mode
    assert settings.tuning.feedforward == mode
    for procedure, own in zip(settings.procedures, default.procedures, strict=True):
        assert procedure.tuning == dataclasses.replace(own.tuning, feedforward=mode)
        assert procedure.to_dict()["tuning"]["feedforward"] == mode
        assert procedure.kinds == own.kinds  # the second procedures never tune pd-gravity
    # Flatness holds the gravity voltage: the gravity-compensated PD is left out there.
    paper = [k.name for k in settings.paper_kinds()]
    assert paper == (["t1", "it2", "pd", "pd-gravity"] if mode == "none" else ["t1", "it2", "pd"])
    # A procedure whose own feed-forward the flag changes gets another cache key; one whose
    # own it repeats keeps its key, and so its cached tunings (they are the same tunings).
    ours, theirs = _identities(settings), _identities(default)
    assert set(ours) <= set(theirs)
    for (name, kind), identity in ours.items():
        assert identity["feedforward"] == mode
        own = "none" if name == "paper" else "flatness"
        assert (identity == theirs[name, kind]) == (own == mode), (name, kind)


def test_the_override_is_carried_or_refused_by_the_settings():
    with pytest.raises(ValueError, match="feedforward_override = 'ff'"):
        StudySettings(feedforward_override="ff")
    with pytest.raises(ValueError, match="too far for a planned start"):
        StudySettings(feedforward_override="flatness+start")
    # The procedures must carry the override: a mismatch is refused, not silently mixed.
    with pytest.raises(ValueError, match="procedure 'deployable' has feed-forward 'flatness'"):
        StudySettings(feedforward_override="none")
    with pytest.raises(ValueError, match="the paper procedure has feed-forward 'none'"):
        StudySettings(feedforward_override="flatness")


def test_shipped_tunings_run_with_the_override():
    kinds = tuple(k for k in STUDY_KINDS if not k.gravity_compensation)
    own = shipped_tunings(kinds)
    overridden = shipped_tunings(kinds, feedforward="flatness")
    for name, [tuning] in overridden.items():
        assert own[name][0].controller.feedforward == "none"
        assert tuning.controller.feedforward == "flatness"
        # The same gains and the same file: only the feed-forward is new.
        assert np.array_equal(tuning.controller.to_vector(), own[name][0].controller.to_vector())
        assert tuning.path == own[name][0].path and tuning.cost == own[name][0].cost


def test_the_report_says_what_the_override_left_out():
    from flexjoint_mj.reproduce.report import markdown

    flat, plain = (types.SimpleNamespace(settings=quick_settings(feedforward=mode))
                   for mode in ("flatness", None))
    assert markdown._gravity_note(plain) == "" and markdown._override_line(plain) is None
    note = markdown._gravity_note(flat)
    assert note.startswith("PD + gravity compensation is left out of this run")
    assert note.count(". ") == 0  # one sentence
    assert note in markdown._kinds_line(flat)
    assert "`--feedforward flatness`" in markdown._override_line(flat)
    assert "shipped files" in markdown._override_line(flat)


# -- Monte-Carlo plants ----------------------------------------------------------------


def test_drawn_plants_scale_m_k_r_km_and_kb_together():
    factors, plants = experiments.draw_plants(50, 0.2, seed=7)
    assert factors.shape == (50, 4, 2)
    assert np.all((factors >= 0.8) & (factors <= 1.2))
    for row, plant in zip(factors, plants, strict=True):
        for i, name in enumerate(experiments.PERTURBED_FIELDS):
            # One multiplication of the nominal value: exact.
            assert getattr(plant, name) == tuple(np.multiply(getattr(PAPER_PLANT, name), row[i]))
        assert plant.Kb == tuple(np.multiply(PAPER_PLANT.Kb, row[3]))
        assert plant.I == PAPER_PLANT.I and plant.L == PAPER_PLANT.L
    again, _ = experiments.draw_plants(50, 0.2, seed=7)
    assert np.array_equal(factors, again)  # same seed, same draws, bit for bit


# -- command line ----------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["--seeds", "0"],
    ["--seeds", "two"],
    ["--quick", "--seeds", "2"],
    ["--quick", "--no-videos"],
    ["--threads", "0"],
    ["--json", "results.txt"],
    ["--out", "a-file.txt"],
    ["--bogus"],
    ["--feedforward", "gravity"],
    ["--quick", "--feedforward"],
    ["--feedforward", "flatness+start"],  # the study's set points cannot be planned
    ["--scenario", "nowhere"],
    ["--scenario", "tracking"],  # Simulation 3 runs it already
    ["--scenario", "missing.json"],
    ["--scenario", "open.json"],  # open-loop voltages: no controller to run
    ["--scenario", "excite.json", "--json", "excite.json"],  # would overwrite its input
])
def test_bad_arguments_give_one_line_and_status_2(argv, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file.txt").write_text("not a folder")
    (tmp_path / "open.json").write_text(json.dumps(
        {"name": "open", "duration_s": 0.2, "q0": [-0.5, 0.0],
         "voltage": {"type": "samples", "values_v": [[1.0, 0.0]] * 201}}))
    write_scenario_file(_excitation(2.0), tmp_path / "excite.json")
    try:
        status = reproduce_main(argv)
    except SystemExit as exit_:  # argparse's own refusals exit inside parse_args
        status = exit_.code
    captured = capsys.readouterr()
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m flexjoint_mj.reproduce: error:")
    assert not (tmp_path / "renders").exists()  # refused before anything is written


# -- the quick run, end to end ----------------------------------------------------------


# The paper's Figs. 8-18 counterparts and the study's own figures.
FIGURES = (
    "fig08-setpoint-table3.png", "fig08-setpoint-table3-inverse-k2.png",
    "fig09-10-tracking-table3.png", "fig09-10-tracking-table3-inverse-k2.png",
    "fig11-membership-it2.png", "fig12-membership-t1.png", "fig13-convergence.png",
    "fig14-setpoint-tuned.png", "fig15-tracking-tuned.png", "fig16-sine-tuned.png",
    "fig17-delay-0.2s.png", "fig18-delay-0.3s.png", "table5-disturbance.png",
    "robustness-monte-carlo.png", "robustness-grid.png",
    # The tuning procedures side by side.
    "procedures-setpoint.png", "procedures-voltages.png", "procedures-table5.png",
    "procedures-monte-carlo.png",
    # The measurement levels.
    "measurement-levels.png",
)


def _excitation(seconds: float):
    """The identification experiment (a scenario file's content) of that length."""
    from flexjoint_mj.identification.design import DesignSettings, _scenario

    return _scenario(DesignSettings(duration_s=seconds), 1.0)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    # The study also runs a scenario file, as identify --design writes them.
    write_scenario_file(_excitation(2.0), out / "excite.json")
    process = subprocess.run(
        [sys.executable, "-m", "flexjoint_mj.reproduce", "--quick", "--out", str(out / "report"),
         "--json", str(out / "copy.json"), "--scenario", "excite.json"],
        capture_output=True, text=True, cwd=out, timeout=600)
    assert process.returncode == 0, process.stderr
    return out / "report", process


def _png_is_drawn(path):
    from PIL import Image

    with Image.open(path) as image:
        grey = image.convert("L")
        low, high = grey.getextrema()
        return image.format == "PNG" and min(image.size) >= 100 and high - low > 100


@pytest.mark.slow
def test_quick_run_writes_every_section_figure_and_claim(quick_run):
    folder, process = quick_run
    text = (folder / "report.md").read_text()
    headings = [line[3:] for line in text.splitlines() if line.startswith("## ")]
    assert headings == list(report.SECTIONS)
    assert "Quick run" in text
    results = json.loads((folder / "results.json").read_text())
    assert json.loads((folder.parent / "copy.json").read_text()) == results
    for key in ("meta", "tunings", "best_seed", "sim1", "sim2", "sim3", "table5", "sim5",
                "fair_comparison", "robustness", "claims", "verdict_counts", "figures",
                "measurement"):
        assert key in results
    assert results["meta"]["quick"] is True
    keys = [claim["key"] for claim in results["claims"]]
    assert len(keys) == 11 and len(set(keys)) == 11
    summary = text.split("## Summary of the claims")[1].split("\n## ")[0]
    table_rows = [line for line in summary.splitlines()
                  if line.startswith("| ") and "**" in line and any(
                      f"**{v}**" in line for v in (REPRODUCED, PARTLY, NOT_REPRODUCED))]
    assert len(table_rows) == 11
    for claim in results["claims"]:
        # One seed per kind: no seed statistics, so nothing is judged significant.
        assert claim["verdict"] in (REPRODUCED, PARTLY, NOT_REPRODUCED)
        if claim["key"] in ("pso_it2_below_t1", "table5_it2_below_t1", "sim5_delay"):
            assert claim["verdict"] != REPRODUCED
    assert sorted(f["file"] for f in results["figures"]) == sorted(FIGURES)
    for figure in results["figures"]:
        path = folder / figure["file"]
        assert path.is_file() and f"]({figure['file']})" in text
        assert _png_is_drawn(path), figure["file"]
        assert path.stat().st_size <= 150_000, figure["file"]  # small PNGs (docs/reproduction.md)
    for line in process.stdout.splitlines()[:11]:
        assert line.strip().split("  ")[0] in (REPRODUCED, PARTLY, NOT_REPRODUCED)
    # Every tuned controller of Simulation 3 re-run on MuJoCo, on every scenario.
    checks = results["robustness"]["scenario_crosscheck"]
    assert {(c["kind"], c["scenario"]) for c in checks} == {
        (kind, scenario) for kind in results["tunings"] for scenario in results["sim3"]}
    largest = results["robustness"]["largest_scenario_gap"]
    # On the set point the two plants agree to rounding for the shipped controllers
    # (measured <= 4e-5, T1's stick phases); 1e-3 leaves room without hiding a real gap.
    assert all(row["setpoint"] < 1e-3 for row in largest.values())
    assert "Every tuned seed on MuJoCo, scenario by scenario" in text


@pytest.mark.slow
def test_quick_run_runs_the_scenario_file_beside_simulation_3(quick_run):
    folder, _ = quick_run
    results = json.loads((folder / "results.json").read_text())
    assert results["added_scenario"] == {"name": "excitation", "given": "excite.json"}
    assert results["meta"]["settings"]["scenario"] == "excite.json"
    added = results["sim3"]["excitation"]
    assert set(added) == set(results["tunings"])
    text = (folder / "report.md").read_text()
    assert "The same tuned seeds on `excitation` (`--scenario excite.json`" in text
    assert all(math.isfinite(m) and m > 0.0 for r in added.values() for m in r["mrse"])
    # The twin's figure is checked on MuJoCo like the other scenarios of Simulation 3.
    assert any(c["scenario"] == "excitation"
               for c in results["robustness"]["scenario_crosscheck"])
    # And simulate runs the same file like a named scenario, to the same figure: the
    # twin and the per-step analytic loop take the same steps, rounding apart.
    shipped = ROOT / "flexjoint_mj" / "data" / "tuned" / "paper" / "it2.json"
    out = folder.parent / "excite-it2.json"
    subprocess.run([sys.executable, "-m", "flexjoint_mj.simulate", "--params", str(shipped),
                    "--scenario", "excite.json", "--plant", "analytic", "--json", str(out)],
                   check=True, capture_output=True, cwd=folder.parent, timeout=300)
    assert json.loads(out.read_text())["mrse"] == pytest.approx(added["it2"]["mrse"][0],
                                                                rel=1e-9)


@pytest.mark.slow
def test_quick_run_judges_the_claims_again_under_every_procedure(quick_run):
    folder, _ = quick_run
    results = json.loads((folder / "results.json").read_text())
    side = results["procedures"]
    assert set(side) == {"procedures", "verdicts", "robust_vs_nominal", "wide_sample"}
    entries = side["procedures"]
    assert list(entries) == ["paper", "deployable", "matched", "robust"]
    assert entries["paper"]["kinds"] == ["t1", "it2", "pd", "pd-gravity"]
    assert entries["deployable"]["kinds"] == ["t1", "it2", "pd"]
    assert entries["robust"]["kinds"] == entries["matched"]["kinds"] == ["t1", "it2"]
    assert entries["robust"]["tuning"]["draws"] > 0 and entries["matched"]["tuning"]["draws"] == 0
    # The control differs from the procedure on draws in the draws alone.
    assert {k: v for k, v in entries["robust"]["tuning"].items() if k != "draws"} == {
        k: v for k, v in entries["matched"]["tuning"].items() if k != "draws"}
    for name, entry in entries.items():
        assert [c["key"] for c in entry["claims"]] == list(PROCEDURE_CLAIMS), name
        for kind in entry["kinds"]:
            assert len(entry["setpoint"][kind]["effort"]["reversals"]) == 1  # one seed
            assert len(entry["wide"]["mrse"][kind][0]) == results["robustness"][
                "monte_carlo"]["draws"]
        if name != "paper":
            # Tuned in --quick at the tiny swarm the report states.
            assert entry["tuning"]["particles"] * entry["tuning"]["iterations"] == 72
            assert all(t["parameters"]["feedforward"] == "flatness"
                       for items in entry["tunings"].values() for t in items)
    # The paper procedure's re-judged claims are the summary's, verdict for verdict.
    summary = {c["key"]: c for c in results["claims"]}
    for claim in entries["paper"]["claims"]:
        if claim["key"] in summary:
            assert claim == summary[claim["key"]]
    assert set(side["verdicts"]) == set(PROCEDURE_CLAIMS)
    assert {(r["kind"], r["against"], r["sample"]) for r in side["robust_vs_nominal"]} == {
        (k, a, s) for k in ("t1", "it2") for a in ("matched", "deployable", "paper")
        for s in ("study", "wide")}
    text = (folder / "report.md").read_text()
    section = text.split("## Two tuning procedures side by side")[1].split("\n## ")[0]
    assert "**Quick run.**" in section and "12 particles x 6 iterations" in section
    assert "Gravity-compensated PD is not tuned" in section
    assert "A larger run would add" in section


def _reproduce(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "flexjoint_mj.reproduce", *argv],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.mark.slow
def test_quick_run_under_a_feedforward_override(quick_run, tmp_path):
    # The quick run's second procedures are cached with their own flatness: under
    # --feedforward none their cache keys differ and the cache is refused before any
    # work; under --feedforward flatness the keys are theirs and every one is reused, so
    # this costs the paper procedure's runs alone.
    folder, _ = quick_run
    out = tmp_path / "override"
    shutil.copytree(folder / "tunings", out / "tunings")
    refused = _reproduce("--quick", "--feedforward", "none", "--out", str(out), cwd=tmp_path)
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 2 and len(lines) == 1, refused.stderr
    assert "other settings (feedforward differ)" in lines[0]
    assert not (out / "report.md").exists()
    process = _reproduce("--quick", "--feedforward", "flatness", "--out", str(out), cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    assert ": tuning" not in process.stderr and ": cached" in process.stderr
    results = json.loads((out / "results.json").read_text())
    assert results["meta"]["settings"]["feedforward_override"] == "flatness"
    assert list(results["kinds"]) == ["t1", "it2", "pd"]  # no gravity-compensated PD
    entries = results["procedures"]["procedures"]
    assert {name: entry["feedforward"] for name, entry in entries.items()} == dict.fromkeys(
        ["paper", "deployable", "matched", "robust"], "flatness")
    assert all(t["parameters"]["feedforward"] == "flatness"
               for items in results["tunings"].values() for t in items)
    text = (out / "report.md").read_text()
    assert "- Feed-forward: `--feedforward flatness`" in text
    baselines = text.split("## Baselines")[1].split("\n## ")[0]
    assert "PD + gravity compensation is left out of this run" in baselines
    assert "--plant analytic --feedforward flatness --json it2.json" in text


@pytest.mark.slow
def test_quick_run_measures_both_procedures_through_the_sensor_levels(quick_run):
    folder, _ = quick_run
    results = json.loads((folder / "results.json").read_text())
    measurement = results["measurement"]
    assert list(measurement["procedures"]) == ["paper", "deployable"]
    labels = [level["label"] for level in measurement["levels"]]
    assert labels[:2] == ["ideal", "realistic"] and len(labels) >= 4
    assert measurement["levels"][-1]["sensors"]["link_noise_rad"] > 0.0
    for name, entry in measurement["procedures"].items():
        assert entry["kinds"] == results["procedures"]["procedures"][name]["kinds"]
        claim = entry["claim"]
        assert claim["key"] == "measurement_it2_degrades_less"
        assert claim["verdict"] != REPRODUCED  # one seed per kind in --quick
        assert measurement["verdicts"][name] == claim["verdict"]
        for kind in entry["kinds"]:
            assert len(entry["medians"][kind]["mrse"]) == len(labels)
            # The ideal level is Simulation 3's run of the same seed (paper) or the
            # procedure's own set point (deployable).
            assert entry["seed_mrse"][kind][0][0] == results["procedures"]["procedures"][
                name]["setpoint"][kind]["mrse"][0]
    assert "measurement" in results["meta"]["stage_seconds"]
    text = (folder / "report.md").read_text()
    section = text.split("## Measurement uncertainty")[1].split("\n## ")[0]
    assert "**Rule 13 under each procedure:**" in section and "measurement-levels.png" in section
    assert "Measurement uncertainty (paper procedure)" in text.split("\n## ")[1]


@pytest.mark.slow
def test_quick_run_states_the_measured_machine_and_no_fixed_phrase(quick_run):
    import platform

    import mujoco
    import numba

    folder, _ = quick_run
    machine = json.loads((folder / "results.json").read_text())["meta"]["machine"]
    # The run is a subprocess of this interpreter, with the same packages and machine.
    assert machine == {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                       "python_version": platform.python_version(),
                       "numpy_version": np.__version__, "numba_version": numba.__version__,
                       "mujoco_version": mujoco.__version__}
    text = (folder / "report.md").read_text()
    setup = text.split("## How the study was run")[1].split("\n## ")[0]
    for value in machine.values():
        assert str(value) in setup
    assert "shared with other jobs" not in text

def _simulated_mrse(tmp_path, params_file, amplitude, integrator="auto"):
    out = tmp_path / "simulate.json"
    subprocess.run(
        [sys.executable, "-m", "flexjoint_mj.simulate", "--params", str(params_file),
         "--scenario", "setpoint", "--disturbance", f"{amplitude:g}", "--plant", "analytic",
         "--integrator", integrator, "--json", str(out)],
        check=True, capture_output=True, cwd=tmp_path, timeout=300)
    return json.loads(out.read_text())["mrse"]


def _table5_cell(results, kind, amplitude):
    table = results["table5"]
    column = table["amplitudes_v"].index(amplitude)
    return table[kind]["mrse"][results["best_index"][kind]][column]


@pytest.mark.slow
def test_a_quick_table5_cell_is_rederived_by_simulate(quick_run, tmp_path):
    folder, _ = quick_run
    results = json.loads((folder / "results.json").read_text())
    shipped = ROOT / "flexjoint_mj" / "data" / "tuned" / "paper" / "it2.json"
    # The twin and the per-step analytic loop integrate the same scheme (the same steps)
    # with the same held voltages; they differ only by rounding, far inside 1e-9.
    assert _simulated_mrse(tmp_path, shipped, 2.0) == pytest.approx(
        _table5_cell(results, "it2", 2.0), rel=1e-9)


@pytest.mark.slow
def test_a_quick_deployable_cell_is_rederived_by_simulate(quick_run, tmp_path):
    folder, _ = quick_run
    results = json.loads((folder / "results.json").read_text())
    deployable = results["procedures"]["procedures"]["deployable"]
    index = deployable["best_index"]["it2"]
    params = folder / "tunings" / "quick" / "deployable" / deployable["tunings"]["it2"][index][
        "file"]
    assert json.loads(params.read_text())["feedforward"] == "flatness"
    column = results["table5"]["amplitudes_v"].index(2.0)
    cell = deployable["table5"]["it2"]["mrse"][index][column]
    # The file's own feed-forward, applied by the per-step loop as by the twin: rounding.
    assert _simulated_mrse(tmp_path, params, 2.0) == pytest.approx(cell, rel=1e-9)
    text = (folder / "report.md").read_text()
    assert f"--params tunings/quick/deployable/{params.name}" in text


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["it2", "pd-gravity"])
def test_the_shipped_report_is_rederived_by_simulate(kind, tmp_path):
    results = json.loads((ROOT / "renders" / "reproduction" / "results.json").read_text())
    assert results["meta"]["quick"] is False
    shipped = ROOT / "flexjoint_mj" / "data" / "tuned" / "paper" / f"{kind}.json"
    meta = json.loads(shipped.read_text())["meta"]
    assert meta["seed"] == results["best_seed"][kind]  # the shipped file is the best seed
    # A report from before the adaptive scheme records no integrator: it ran fixed
    # 0.5 ms RK4, which simulate reproduces with --integrator rk4.
    integrator = results["meta"].get("integrator", "rk4")
    # The cell was computed on the machine that made the report, so its last bits are
    # that machine's. How far another machine's rounding can move it is the loop's own
    # property: the paper's IT2 chatters, and a stiffness changed by 1e-12 moves its
    # MRSE by about 1e-6 (measured), while the PD's moves by 1e-12. The figure must lie
    # within that scatter (at least 1e-9, rounding between two implementations); a
    # change of the model or the loop moves it by orders more.
    cell = _table5_cell(results, kind, 2.0)
    assert _simulated_mrse(tmp_path, shipped, 2.0, integrator) == pytest.approx(
        cell, rel=max(1e-9, _rounding_scatter(shipped, integrator)))


def _rounding_scatter(params_file, integrator) -> float:
    """Largest relative move of the set point's MRSE (2 V pulses) under 1e-12 nudges of K.

    Measured on the twin, the same loop as the per-step one to rounding, in one batch.
    """
    from flexjoint_mj.kinds.files import load_controller
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.signals import Disturbance
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    controller = load_controller(params_file)
    plants = [dataclasses.replace(PAPER_PLANT, K=tuple(k * (1.0 + i * 1e-12)
                                                       for k in PAPER_PLANT.K))
              for i in (0, -1, 1, 2)]
    batch = ControllerBatch.from_controllers([controller] * len(plants))
    mrse = simulate_batch(batch, get_scenario("setpoint"), disturbance=Disturbance(2.0),
                          params=plants, integrator=integrator).mrse
    return float(np.max(np.abs(mrse[1:] / mrse[0] - 1.0)))
