"""The study's tuning procedures side by side: the paper's, the deployable one, and the
deployable one on plant draws.

The paper tunes on the set-point MRSE alone (Simulation 3); that lets the swarm pick
chattering loops whose MRSE is rounding luck. The second procedure tunes every kind
with the deployable objective (:mod:`flexjoint_mj.objectives`: MRSE plus weighted
voltage variation, worst over the plant and a physically identical nudge) and flatness
feed-forward (``--feedforward`` overrides every procedure's), on the same set point, so
that the paper's set-point claims can be judged again under it with the same rules;
the third tunes T1 and IT2 on plant draws too, so that the paper's credit of
robustness to IT2's footprint of uncertainty meets a fair test (both kinds tuned for
robustness, then run on plants neither was tuned on).

:func:`evaluate_procedure` runs one procedure's tunings through the set-ups those
claims use (the set point recorded, Table 5, Simulation 5, the study's Monte-Carlo
plants, and a second sample with every constant but the geometry in error);
:func:`judge_procedure` re-judges :data:`PROCEDURE_CLAIMS` with the functions of
:mod:`.claims`. :func:`evaluate_measurement` runs a procedure's tunings through the
sensor levels of the measurement section and judges rule 13. No printing and no
files: :mod:`.study` runs the stages.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint_mj import uncertainty
from flexjoint_mj.reproduce import claims as rules
from flexjoint_mj.reproduce import experiments
from flexjoint_mj.reproduce.claims import Claim
from flexjoint_mj.reproduce.experiments import MonteCarlo, Runs, SensorRuns
from flexjoint_mj.reproduce.settings import StudySettings, TuningSettings

__all__ = ["ProcedureResults", "PROCEDURE_CLAIMS", "WIDE_FIELDS", "WIDE_SEED_OFFSET",
           "evaluate_procedure", "judge_procedure", "MeasurementResults",
           "evaluate_measurement"]

PROCEDURE_CLAIMS = ("pso_it2_below_t1", "table5_it2_below_t1", "table5_gap_grows",
                    "table5_t1_degrades", "sim5_delay", "param_error_it2_below_t1")
"""The claims judged again under every procedure (rules 5, 1, 2, 3, 11 and 12 of
:mod:`.claims`): those made on the set point, where every procedure tunes."""

WIDE_FIELDS = uncertainty.ALL_BUT_GEOMETRY
"""Constants of the second Monte-Carlo sample: every one but the lengths and gear ratios
(what the procedure on plant draws is tuned against)."""

WIDE_SEED_OFFSET = 1
"""The second sample's generator seed is the study's plus this, so that its plants are
neither the study's nor the tuning's (:attr:`flexjoint_mj.objectives.Objective.draw_seed`)."""


@dataclasses.dataclass(frozen=True, eq=False)
class ProcedureResults:
    """One tuning procedure's tunings and the set-ups of the re-judged claims.

    Attributes
    ----------
    name : str
        ``"paper"``, ``"deployable"`` or ``"robust"``.
    title : str
        Name in the report.
    tuning : TuningSettings or None
        Its swarm and objective (None: the shipped paper files of ``--quick``).
    feedforward : {"none", "flatness"}
        The feed-forward its controllers ran with (its tuning's; for the shipped
        files, none unless ``--feedforward`` overrode it).
    tunings : dict of str to list of Tuning
        Kind name to its tunings in seed order.
    best : dict of str to Tuning
        Kind name to its best seed (lowest swarm cost).
    setpoint : dict of str to Runs
        Every seed on the nominal set point, recorded, the best seed kept whole.
    table5 : dict of str to ndarray
        Kind name to set-point MRSE, shape (seeds, amplitudes), rad.
    sim5 : dict
        ``{delay_s: {kind: Runs}}``, recorded.
    monte_carlo : MonteCarlo
        Every seed on the study's Monte-Carlo plants (m, K, R, Km).
    wide : MonteCarlo
        Every seed on plants with every constant but the geometry in error.
    claims : list of Claim
        :data:`PROCEDURE_CLAIMS` judged on this procedure's tunings (empty without
        both T1 and IT2).
    """

    name: str
    title: str
    tuning: TuningSettings | None
    feedforward: str
    tunings: Mapping[str, list[Any]]
    best: Mapping[str, Any]
    setpoint: Mapping[str, Runs]
    table5: Mapping[str, np.ndarray]
    sim5: Mapping[float, Mapping[str, Runs]]
    monte_carlo: MonteCarlo
    wide: MonteCarlo
    claims: list[Claim]

    def best_index(self, kind: str) -> int:
        """Return the position of kind's best seed in its list of tunings."""
        return next(i for i, t in enumerate(self.tunings[kind]) if t is self.best[kind])

    def kinds(self) -> tuple[str, ...]:
        """Return the kind names this procedure tuned, in the study's order."""
        return tuple(self.tunings)


def judge_procedure(setpoint: Mapping[str, Runs], table5: Mapping[str, np.ndarray],
                    sim5: Mapping[float, Mapping[str, Runs]], monte_carlo: MonteCarlo,
                    settings: StudySettings) -> list[Claim]:
    """Return :data:`PROCEDURE_CLAIMS` judged with :mod:`.claims`' rules, in that order.

    Parameters
    ----------
    setpoint : mapping
        Kind name to its seeds' :class:`~.experiments.Runs` on the nominal set point.
    table5 : mapping
        Kind name to MRSE, shape (seeds, amplitudes), rad.
    sim5 : mapping
        ``{delay_s: {kind: Runs}}``, recorded.
    monte_carlo : MonteCarlo
        The study's Monte-Carlo sample.
    settings : StudySettings
        The amplitudes, delays and Monte-Carlo spread.

    Returns
    -------
    list of Claim
        Empty when T1 or IT2 is missing.
    """
    if not {"t1", "it2"} <= set(setpoint):
        return []
    amplitudes = settings.table5_amplitudes_v
    overshoot, oscillation = experiments.delay_measures(sim5, settings.delays_s)
    return [
        rules.judge_pso_it2_below_t1(setpoint["t1"].mrse, setpoint["it2"].mrse),
        rules.judge_table5_order(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_gap_growth(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_degradation(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_delay(settings.delays_s, overshoot, oscillation),
        rules.judge_parameter_error(monte_carlo.mrse["t1"], monte_carlo.mrse["it2"],
                                    spread=settings.robustness.spread),
    ]


def evaluate_procedure(name: str, title: str, tuning: TuningSettings | None,
                       tunings: Mapping[str, list[Any]], best: Mapping[str, Any],
                       settings: StudySettings, *,
                       setpoint: Mapping[str, Runs] | None = None,
                       table5: Mapping[str, np.ndarray] | None = None,
                       sim5: Mapping[float, Mapping[str, Runs]] | None = None,
                       monte_carlo: MonteCarlo | None = None,
                       feedforward: str | None = None,
                       executor: Any = None) -> ProcedureResults:
    """Run one procedure's tunings through the claims' set-ups; judge them.

    Set-ups already run (the paper procedure's, by the study's own stages) are passed
    in and not run again; a missing one is run here.

    Parameters
    ----------
    name, title : str
        The procedure.
    tuning : TuningSettings or None
        Its swarm and objective (None for shipped files).
    tunings : mapping
        Kind name to its tunings in seed order.
    best : mapping
        Kind name to its best tuning.
    settings : StudySettings
        The study (amplitudes, delays, Monte-Carlo draws, threads).
    setpoint, table5, sim5, monte_carlo : optional
        Results of the study's own stages for these tunings.
    feedforward : {None, "none", "flatness"}
        The feed-forward the tunings' controllers carry; default the tuning's, needed
        when ``tuning`` is None.
    executor : executor, optional
        Where the batches go (:mod:`flexjoint_mj.cluster`); default here.

    Returns
    -------
    ProcedureResults

    Raises
    ------
    ValueError
        When neither ``tuning`` nor ``feedforward`` says the feed-forward.
    """
    if feedforward is None:
        if tuning is None:
            raise ValueError(f"procedure {name!r}: give its feed-forward when it has no "
                             "tuning settings (shipped files)")
        feedforward = tuning.feedforward
    threads = settings.threads
    robustness = settings.robustness
    plant = settings.plant
    farm = {"threads": threads, "executor": executor}
    keep = {kind: items.index(best[kind]) for kind, items in tunings.items()}
    if setpoint is None:
        setpoint = experiments.tuned_runs(tunings, "setpoint", keep=keep, params=plant,
                                          threads=threads)
    if table5 is None:
        table5 = experiments.table5(tunings, settings.table5_amplitudes_v, params=plant, **farm)
    if sim5 is None:
        sim5 = experiments.delay_runs(tunings, settings.delays_s, keep=keep, params=plant,
                                      **farm)
    if monte_carlo is None:
        monte_carlo = experiments.monte_carlo(tunings, robustness.draws, robustness.spread,
                                              robustness.seed, base=plant, **farm)
    wide = experiments.monte_carlo(tunings, robustness.draws, robustness.spread,
                                   robustness.seed + WIDE_SEED_OFFSET, fields=WIDE_FIELDS,
                                   base=plant, **farm)
    return ProcedureResults(
        name=name, title=title, tuning=tuning, feedforward=feedforward,
        tunings=dict(tunings), best=dict(best),
        setpoint=dict(setpoint), table5=dict(table5), sim5=dict(sim5),
        monte_carlo=monte_carlo, wide=wide,
        claims=judge_procedure(setpoint, table5, sim5, monte_carlo, settings))




@dataclasses.dataclass(frozen=True, eq=False)
class MeasurementResults:
    """One procedure's tunings through the sensor levels, and the verdict of rule 13.

    Attributes
    ----------
    name : str
        The procedure (``"paper"`` or ``"deployable"``).
    title : str
        Its name in the report.
    runs : SensorRuns
        Every seed of every kind on the set point at every level.
    claim : Claim or None
        Rule 13 (:func:`~.claims.judge_measurement`); None without both T1 and IT2.
    """

    name: str
    title: str
    runs: SensorRuns
    claim: Claim | None


def evaluate_measurement(name: str, title: str, tunings: Mapping[str, list[Any]],
                         settings: StudySettings, *, executor: Any = None
                         ) -> MeasurementResults:
    """Run one procedure's tunings through the measurement levels; judge rule 13.

    Parameters
    ----------
    name, title : str
        The procedure.
    tunings : mapping
        Kind name to its tunings in seed order.
    settings : StudySettings
        The study (its :attr:`~.settings.StudySettings.measurement` levels on its
        :meth:`~.settings.StudySettings.measurement_base` sensors, plant, threads).
    executor : executor, optional
        Where the batches go (:mod:`flexjoint_mj.cluster`); default here.

    Returns
    -------
    MeasurementResults
    """
    measurement = settings.measurement
    base = settings.measurement_base()
    runs = experiments.sensor_runs(tunings, measurement.levels(settings.plant, base),
                                   measurement.seeds(base), labels=measurement.labels(base),
                                   params=settings.plant, threads=settings.threads,
                                   executor=executor)
    claim = None
    if {"t1", "it2"} <= set(tunings):
        claim = rules.judge_measurement(runs.labels, {k: runs.seed_mrse(k) for k in tunings},
                                        procedure=name)
    return MeasurementResults(name=name, title=title, runs=runs, claim=claim)
