"""The whole study: tunings, the paper's five simulations, baselines, robustness, verdicts,
and the paper's set-point claims judged again under the second tuning procedures.

:func:`run_study` runs every stage in order and returns one frozen
:class:`StudyResults`; :mod:`.report` turns it into Markdown, figures and JSON.
Progress goes through a :class:`Progress` object (the command line draws it); nothing
here prints. Under ``--feedforward`` (:attr:`~.settings.StudySettings.feedforward_override`)
every controller the study runs carries that feed-forward: the tunings, the shipped
files of ``--quick`` and the Table 3 presets.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from flexjoint_mj.reproduce import claims as rules
from flexjoint_mj.reproduce import experiments
from flexjoint_mj.reproduce.claims import Claim
from flexjoint_mj.reproduce.experiments import CrossCheck, MonteCarlo, Runs, ScenarioCheck
from flexjoint_mj.reproduce.procedures import (
    MeasurementResults,
    ProcedureResults,
    evaluate_measurement,
    evaluate_procedure,
)
from flexjoint_mj.reproduce.settings import (
    MEASUREMENT_PROCEDURES,
    PAPER_FEEDFORWARD,
    STUDY_KINDS,
    TRACKED_SCENARIOS,
    StudySettings,
    feedforward_words,
    study_scenario,
)
from flexjoint_mj.reproduce.tuning import Tuning, best_tuning, shipped_tunings, tune_all

__all__ = ["Progress", "StudyResults", "run_study", "judge", "kinds_in", "STAGES",
           "TRACKED_SCENARIOS", "PAPER_PROCEDURE_TITLE", "paper_procedure_title"]

STAGES = ("tuning", "simulation 1", "simulation 2", "simulation 3", "table 5",
          "simulation 5", "monte carlo", "grid", "mujoco check", "procedures", "measurement",
          "claims")
"""The stages of :func:`run_study`, in order (the report adds its own)."""



def paper_procedure_title(feedforward: str = PAPER_FEEDFORWARD) -> str:
    """Return the paper procedure's name in the report's side-by-side section."""
    return f"paper (MRSE alone, {feedforward_words(feedforward)})"


PAPER_PROCEDURE_TITLE = paper_procedure_title()
"""The paper procedure's name with its own feed-forward (none)."""


class Progress:
    """Receives the study's progress; every method does nothing here (subclass it).

    The study calls :meth:`stage` when a stage starts, :meth:`tuning` before each
    tuning and :meth:`iteration` after each swarm iteration; it polls
    :meth:`stop_requested` after each iteration (True stops the tuning, its checkpoint
    intact).
    """

    def stage(self, name: str, index: int, total: int) -> None:
        """A stage starts (``index`` from 1 of ``total``)."""

    def tuning(self, kind: str, seed: int, how: str, iterations: int) -> None:
        """A tuning starts: ``how`` is ``"cache"``, ``"resume"`` or ``"new"``."""

    def iteration(self, record: Any) -> None:
        """A swarm iteration finished (:class:`flexjoint_mj.pso.PSOIteration`)."""

    def stop_requested(self) -> bool:
        """Return whether the user asked to stop (the study then stops its tuning)."""
        return False


@dataclasses.dataclass(frozen=True, eq=False)
class StudyResults:
    """Everything the study measured.

    Attributes
    ----------
    settings : StudySettings
        What was run.
    tunings : dict of str to list of Tuning
        Kind name to its tunings in seed order.
    best : dict of str to Tuning
        Kind name to its best seed (lowest swarm cost).
    sim1, sim2 : dict
        ``{reading: {"t1": Runs, "it2": Runs}}``: the presets on the set point
        (Simulation 1) and on the tracking scenario (Simulation 2).
    sim3 : dict
        ``{scenario: {kind: Runs}}``: every tuned seed on the set point, the tracking
        scenario and eq. 59 (Simulation 3), and on the settings' ``scenario`` if any
        (under its name).
    table5 : dict of str to ndarray
        Kind name to set-point MRSE, shape (seeds, amplitudes), rad (Simulation 4).
    sim5 : dict
        ``{delay_s: {kind: Runs}}`` (Simulation 5).
    monte_carlo : MonteCarlo
        Parameter-error draws and every tuned seed's MRSE on them.
    grid : dict of str to ndarray
        Kind name to MRSE over amplitude x delay, shape (seeds, amplitudes, delays), rad.
    crosschecks : list of CrossCheck
        Monte-Carlo plants re-run on MuJoCo.
    scenario_checks : list of ScenarioCheck
        Every tuned seed of Simulation 3 re-run on MuJoCo, per scenario.
    claims : list of Claim
        The verdicts.
    timings : dict of str to float
        Seconds spent in each stage.
    procedures : dict of str to ProcedureResults
        ``"paper"`` (the tunings above) and each of the settings' second procedures:
        their tunings on the set-ups of the re-judged claims, and the verdicts.
    measurement : dict of str to MeasurementResults
        The procedures of :data:`~.settings.MEASUREMENT_PROCEDURES` that ran, through
        the sensor levels, with the verdict of rule 13.
    """

    settings: StudySettings
    tunings: Mapping[str, list[Tuning]]
    best: Mapping[str, Tuning]
    sim1: Mapping[str, Mapping[str, Runs]]
    sim2: Mapping[str, Mapping[str, Runs]]
    sim3: Mapping[str, Mapping[str, Runs]]
    table5: Mapping[str, np.ndarray]
    sim5: Mapping[float, Mapping[str, Runs]]
    monte_carlo: MonteCarlo
    grid: Mapping[str, np.ndarray]
    crosschecks: list[CrossCheck]
    scenario_checks: list[ScenarioCheck]
    claims: list[Claim]
    timings: Mapping[str, float]
    procedures: Mapping[str, ProcedureResults] = dataclasses.field(default_factory=dict)
    measurement: Mapping[str, MeasurementResults] = dataclasses.field(default_factory=dict)

    def best_index(self, kind: str) -> int:
        """Return the position of kind's best seed in its list of tunings."""
        return next(i for i, t in enumerate(self.tunings[kind]) if t is self.best[kind])


def judge(sim1, sim2, sim3, table5, sim5, settings: StudySettings) -> list[Claim]:
    """Return the verdict of every claim, in the paper's order.

    Parameters are the fields of :class:`StudyResults` of the same names.
    """
    def per_reading(runs, pick):
        return {r: {k: pick(runs[r][k]) for k in ("t1", "it2")} for r in runs}

    def first(name):
        return lambda runs: runs.metric(name)[0]

    preset_mrse = per_reading(sim1, lambda runs: float(runs.mrse[0]))
    amplitudes = settings.table5_amplitudes_v
    delays = settings.delays_s
    overshoot, oscillation = experiments.delay_measures(sim5, delays)
    return [
        rules.judge_sim1_it2_better(preset_mrse),
        rules.judge_sim1_shape(per_reading(sim1, first("overshoot")),
                               per_reading(sim1, first("steady_state_error"))),
        rules.judge_sim2_error_size(per_reading(sim2, first("max_abs_error"))),
        rules.judge_sim2_voltages(per_reading(sim2, first("peak_voltage")),
                                  per_reading(sim2, first("voltage_sign_changes")),
                                  settings.plant.voltage_limit),
        rules.judge_pso_improves(preset_mrse, {k: sim3["setpoint"][k].mrse
                                               for k in ("t1", "it2")}),
        rules.judge_pso_it2_below_t1(sim3["setpoint"]["t1"].mrse, sim3["setpoint"]["it2"].mrse),
        rules.judge_tuned_tracking_size({k: sim3["tracking"][k].metric("max_abs_error")
                                         for k in ("t1", "it2")}),
        rules.judge_table5_order(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_gap_growth(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_degradation(amplitudes, table5["t1"], table5["it2"]),
        rules.judge_delay(delays, overshoot, oscillation),
    ]


def run_study(settings: StudySettings, out_dir: pathlib.Path, *,
              progress: Progress | None = None, executor: Any = None) -> StudyResults:
    """Run the whole study; return its results (files: only the tunings cache).

    Parameters
    ----------
    settings : StudySettings
        What to run (:func:`~flexjoint_mj.reproduce.settings.full_settings` or
        :func:`~flexjoint_mj.reproduce.settings.quick_settings`).
    out_dir : pathlib.Path
        Output folder; a full run keeps its tunings in ``out_dir / "tunings"``.
    progress : Progress, optional
        Progress receiver (default: silent).
    executor : executor, optional
        Where the tunings' iterations and the table 5, delay, Monte-Carlo and grid
        batches run (:mod:`flexjoint_mj.cluster`); default here. The results are the
        same bit for bit.

    Returns
    -------
    StudyResults

    Raises
    ------
    TuningInterrupted
        When a stop was requested during a tuning (the checkpoint is kept).
    ValueError
        On a cache made with other settings, or missing shipped files (``--quick``).

    Notes
    -----
    The second procedures' tunings are cached in ``out_dir / "tunings" / <procedure>``
    (``tunings/quick/<procedure>`` for the tiny swarms of ``--quick``, so that a quick
    run never leaves a cache that a full run in the same folder would refuse).
    """
    progress = Progress() if progress is None else progress
    threads = settings.threads
    plant = settings.plant
    timings: dict[str, float] = {}
    clock = {"name": None, "start": 0.0}

    def stage(name: str) -> None:
        now = time.perf_counter()
        if clock["name"] is not None:
            timings[clock["name"]] = now - clock["start"]
        clock["name"], clock["start"] = name, now
        if name is not None:
            progress.stage(name, STAGES.index(name) + 1, len(STAGES))

    stage("tuning")
    feedforward = settings.paper_feedforward
    if settings.quick:
        tunings = shipped_tunings(settings.paper_kinds(),
                                  feedforward=settings.feedforward_override)
    else:
        tunings = tune_all(
            settings.tuning, out_dir / "tunings", threads=threads, plant=plant,
            kinds=settings.paper_kinds(),
            on_start=lambda kind, seed, how: progress.tuning(
                kind.name, seed, how, settings.tuning.iterations),
            on_iteration=progress.iteration, should_stop=progress.stop_requested,
            executor=executor)
    cache = out_dir / "tunings" / ("quick" if settings.quick else "")
    second = {}
    for procedure in settings.procedures:
        second[procedure.name] = tune_all(
            procedure.tuning, cache / procedure.name, threads=threads, plant=plant,
            kinds=procedure.study_kinds(),
            on_start=lambda kind, seed, how, p=procedure: progress.tuning(
                f"{p.name} {kind.name}", seed, how, p.tuning.iterations),
            on_iteration=progress.iteration, should_stop=progress.stop_requested,
            executor=executor)
    best = {name: best_tuning(items) for name, items in tunings.items()}
    keep = {name: items.index(best[name]) for name, items in tunings.items()}

    stage("simulation 1")
    sim1 = experiments.preset_runs("setpoint", settings.readings, params=plant,
                                   threads=threads, feedforward=feedforward)
    stage("simulation 2")
    sim2 = experiments.preset_runs("tracking", settings.readings, params=plant,
                                   threads=threads, feedforward=feedforward)
    stage("simulation 3")
    sim3 = {name: experiments.tuned_runs(tunings, name, keep=keep, params=plant,
                                         threads=threads)
            for name in TRACKED_SCENARIOS}
    added = {}
    if settings.scenario is not None:
        extra = study_scenario(settings.scenario)
        added[extra.name] = extra
        sim3[extra.name] = experiments.tuned_runs(tunings, extra, keep=keep, params=plant,
                                                  threads=threads)
    stage("table 5")
    table5 = experiments.table5(tunings, settings.table5_amplitudes_v, params=plant,
                                threads=threads, executor=executor)
    stage("simulation 5")
    sim5 = experiments.delay_runs(tunings, settings.delays_s, keep=keep, params=plant,
                                  threads=threads, executor=executor)
    robustness = settings.robustness
    stage("monte carlo")
    sample = experiments.monte_carlo(tunings, robustness.draws, robustness.spread,
                                     robustness.seed, base=plant, threads=threads,
                                     executor=executor)
    stage("grid")
    grid = experiments.disturbance_delay_grid(tunings, robustness.amplitudes_v,
                                              robustness.delays_s, params=plant,
                                              threads=threads, executor=executor)
    stage("mujoco check")
    checks = experiments.mujoco_crosscheck({k: (keep[k], best[k]) for k in best}, sample,
                                           robustness.mujoco_checks, nominal=plant)
    scenario_checks = experiments.scenario_crosscheck(tunings, sim3, params=plant,
                                                      scenarios=added)
    stage("procedures")
    procedures = {"paper": evaluate_procedure(
        "paper", paper_procedure_title(feedforward), None if settings.quick else settings.tuning,
        tunings, best, settings, setpoint=sim3["setpoint"], table5=table5, sim5=sim5,
        monte_carlo=sample, feedforward=feedforward, executor=executor)}
    for procedure in settings.procedures:
        items = second[procedure.name]
        procedures[procedure.name] = evaluate_procedure(
            procedure.name, procedure.title, procedure.tuning, items,
            {name: best_tuning(runs) for name, runs in items.items()}, settings,
            executor=executor)
    stage("measurement")
    measurement = {name: evaluate_measurement(name, procedures[name].title,
                                              procedures[name].tunings, settings,
                                              executor=executor)
                   for name in MEASUREMENT_PROCEDURES if name in procedures}
    stage("claims")
    verdicts = judge(sim1, sim2, sim3, table5, sim5, settings)
    stage(None)
    return StudyResults(settings=settings, tunings=tunings, best=best, sim1=sim1, sim2=sim2,
                        sim3=sim3, table5=table5, sim5=sim5, monte_carlo=sample, grid=grid,
                        crosschecks=checks, scenario_checks=scenario_checks,
                        claims=verdicts, timings=timings, procedures=procedures,
                        measurement=measurement)


def kinds_in(results: StudyResults) -> tuple[str, ...]:
    """Return the study kinds present in the results, in the study's order."""
    return tuple(k.name for k in STUDY_KINDS if k.name in results.tunings)
