"""The numbers of the report, derived from a :class:`~flexjoint_mj.reproduce.study.StudyResults`.

Numbers only, no files and no drawing: :func:`results_dict` gathers every number
of the study into the JSON-ready dict that ``results.json`` holds (per seed, per
draw, with the seed summaries, the pairwise comparisons of :data:`PAIRS`, the
Monte-Carlo percentiles and per-seed medians, the disturbance x delay grid and
its IT2 - T1 difference, the largest twin/MuJoCo gaps, and the tuning procedures side
by side with their re-judged claims, :func:`procedures_dict`, and the measurement
levels with rule 13, :func:`measurement_dict`) and a record of the run:
command, date, wall times and the machine and software that ran it
(:func:`machine_facts`). The helpers that the figures and the Markdown also need
are public here, so that a figure and a table always show the same number:
:func:`seed_medians`, :func:`grid_centres`, :func:`grid_difference`,
:func:`search_box_walls`, :func:`measurement_medians` and :func:`format_number` (how
a number is written in a table cell or on a heat map).
"""

from __future__ import annotations

import datetime
import math
import os
import platform
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj import __version__
from flexjoint_mj.jsonutil import clean, json_number
from flexjoint_mj.kinds.files import controller_to_dict
from flexjoint_mj.reproduce import claims as rules
from flexjoint_mj.reproduce.experiments import PERTURBED_FIELDS
from flexjoint_mj.reproduce.procedures import WIDE_FIELDS, WIDE_SEED_OFFSET
from flexjoint_mj.reproduce.settings import study_kind
from flexjoint_mj.reproduce.statistics import compare, seed_medians, summarise
from flexjoint_mj.reproduce.study import TRACKED_SCENARIOS, StudyResults, kinds_in

__all__ = ["results_dict", "machine_facts", "PAIRS", "format_number", "seed_medians",
           "added_scenarios",
           "grid_centres", "grid_difference", "search_box_walls", "procedures_dict",
           "procedure_effort", "robust_comparisons", "measurement_medians", "measurement_dict"]

PAIRS = (("it2", "t1"), ("it2", "pd"), ("t1", "pd"), ("pd-gravity", "pd"),
          ("it2", "pd-gravity"))
"""Pairwise seed comparisons of the fair-comparison section: (claimed lower, higher)."""


def format_number(value: Any, digits: int = 4) -> str:
    """Return a number as the text of a table cell or a heat-map label.

    Parameters
    ----------
    value : float or None
        The number; None and NaN (no value) are written "—", an infinity (a failed
        run) "failed".
    digits : int
        Significant digits; very small and very large values (below 1e-3, from 1e5
        on) are written in exponent notation.

    Returns
    -------
    str
    """
    if value is None:
        return "—"
    value = float(value)
    if math.isnan(value):
        return "—"
    if math.isinf(value):
        return "failed"
    if value != 0.0 and (abs(value) < 1e-3 or abs(value) >= 1e5):
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


def added_scenarios(results: StudyResults) -> list[str]:
    """Return the names of the scenarios of Simulation 3 that ``--scenario`` added."""
    return [name for name in results.sim3 if name not in TRACKED_SCENARIOS]


def _added_scenario(results: StudyResults) -> dict[str, Any] | None:
    """What ``--scenario`` added to Simulation 3 (None: nothing)."""
    names = added_scenarios(results)
    if not names:
        return None
    return {"name": names[0], "given": results.settings.scenario}


def _runs_record(runs) -> dict[str, Any]:
    """Return one Runs as JSON: MRSE, failures and every recorded metric per run."""
    record: dict[str, Any] = {"scenario": runs.scenario, "amplitude_v": runs.amplitude_v,
                              "delay_s": runs.delay_s, "mrse": runs.mrse,
                              "failed": runs.failed, "mrse_summary": summarise(runs.mrse).to_dict()}
    if runs.metrics is not None:
        record["metrics"] = dict(runs.metrics)
    if runs.total_variation_v is not None:
        record["total_variation_v"] = runs.total_variation_v
        record["reversals_0.5V"] = runs.reversals
    return record


def _tuning_record(tuning) -> dict[str, Any]:
    return {"seed": tuning.seed, "cost": tuning.cost, "evaluations": tuning.evaluations,
            "wall_s": tuning.wall_s, "source": tuning.source, "file": tuning.path.name,
            "history": tuning.history, "parameters": controller_to_dict(tuning.controller)}


def _pairwise_of(values: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Compare the kinds of :data:`PAIRS` on one value per seed each."""
    rows = []
    for lower, higher in PAIRS:
        if lower in values and higher in values:
            comparison = compare(values[lower], values[higher])
            rows.append({"kind_lower": lower, "kind_higher": higher,
                         **comparison.to_dict(), "text": comparison.text()})
    return rows


def _pairwise(results: StudyResults) -> list[dict[str, Any]]:
    return _pairwise_of({k: runs.mrse for k, runs in results.sim3["setpoint"].items()})


def grid_centres(values: np.ndarray) -> np.ndarray:
    """Return the seed centre of each disturbance x delay grid cell.

    Parameters
    ----------
    values : ndarray, shape (seeds, A, D)
        MRSE of every seed in every cell (A amplitudes, D delays), rad.

    Returns
    -------
    ndarray, shape (A, D)
        The seed mean per cell, the median where a run of the cell failed, rad.
    """
    return np.array([[summarise(values[:, i, j]).centre for j in range(values.shape[2])]
                     for i in range(values.shape[1])])


def grid_difference(grid: Mapping[str, np.ndarray]) -> dict[str, Any] | None:
    """Return IT2 - T1 per grid cell and whether it exceeds the seed spread either way.

    Parameters
    ----------
    grid : mapping of str to ndarray, shape (seeds, A, D)
        MRSE per kind over the disturbance x delay grid, rad.

    Returns
    -------
    dict or None
        ``"difference"`` (A, D): IT2's cell centre minus T1's, rad (negative: IT2
        better); ``"it2_significantly_lower"`` and ``"it2_significantly_higher"``
        (A, D) of bool: the seed comparison of the cell is significant that way.
        None when the grid lacks T1 or IT2.
    """
    if "t1" not in grid or "it2" not in grid:
        return None
    t1, it2 = grid["t1"], grid["it2"]
    shape = t1.shape[1:]
    lower = np.zeros(shape, dtype=bool)
    higher = np.zeros(shape, dtype=bool)
    for i in range(shape[0]):
        for j in range(shape[1]):
            lower[i, j] = compare(it2[:, i, j], t1[:, i, j]).significant
            higher[i, j] = compare(t1[:, i, j], it2[:, i, j]).significant
    return {"difference": grid_centres(it2) - grid_centres(t1),
            "it2_significantly_lower": lower, "it2_significantly_higher": higher}


def _percentiles(values: Any) -> dict[str, float]:
    values = np.where(np.isfinite(values), values, np.inf)
    return {f"p{q}": float(np.percentile(values, q)) for q in (5, 50, 95)}


def _largest_scenario_gaps(results: StudyResults) -> dict[str, dict[str, float | None]]:
    """Return ``{kind: {scenario: largest relative twin/MuJoCo gap over the seeds}}``."""
    largest: dict[str, dict[str, float | None]] = {}
    for check in results.scenario_checks:
        row = largest.setdefault(check.kind, {})
        gap = json_number(check.relative_gap)
        previous = row.get(check.scenario)
        if check.scenario not in row or (gap is not None and (previous is None or gap > previous)):
            row[check.scenario] = gap
    return largest


def search_box_walls(tuning) -> list[str]:
    """Return the search-box coordinates on which a tuned controller sits.

    Parameters
    ----------
    tuning : Tuning
        One tuned seed of :mod:`flexjoint_mj.reproduce.tuning`.

    Returns
    -------
    list of str
        Names of the coordinates whose unit-box value is within 1e-9 of 0 or 1 (a
        wall of the box: the optimum may lie beyond it); empty when there are none.
    """
    from flexjoint_mj.search_space import search_space

    space = search_space(tuning.kind.controller)
    point = space.encode(tuning.controller.to_vector())
    return [space.names[i] for i in np.flatnonzero((point <= 1e-9) | (point >= 1.0 - 1e-9))]


def _sample_record(sample) -> dict[str, Any]:
    """Return one Monte-Carlo sample of a procedure as JSON: per seed and draw, summaries."""
    return {"mrse": dict(sample.mrse), "nominal": dict(sample.nominal),
            "pooled": {k: {**summarise(v).to_dict(), **_percentiles(v)}
                       for k, v in sample.mrse.items()},
            "seed_medians": {k: seed_medians(v) for k, v in sample.mrse.items()}}


def procedure_effort(runs) -> dict[str, np.ndarray]:
    """Return the voltage effort of a procedure's seeds on the nominal set point.

    Parameters
    ----------
    runs : Runs
        One kind's seeds on the set point (:mod:`.experiments`).

    Returns
    -------
    dict of str to ndarray, shape (seeds,)
        ``"total_variation_v"``: the larger motor's total variation of the applied
        voltage, V; ``"reversals"``: the larger motor's polarity reversals outside a
        0.5 V dead band (the deployable objective's count).
    """
    return {"total_variation_v": np.max(runs.total_variation_v, axis=-1),
            "reversals": np.max(runs.reversals, axis=-1)}


def robust_comparisons(procedures: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Compare, per kind, the tunings on plant draws with the nominal ones under error.

    Parameters
    ----------
    procedures : mapping
        Procedure name to its :class:`~flexjoint_mj.reproduce.procedures.ProcedureResults`;
        nothing is compared without ``"robust"``.

    Returns
    -------
    list of dict
        For each kind of the robust procedure, each nominal procedure that tuned it
        (``"matched"``: the same swarm and seeds without draws; ``"deployable"``: the
        paper's swarm; ``"paper"``) and each sample (``"study"``: m, K, R, Km;
        ``"wide"``: every constant but the geometry): the seed comparison of the
        per-seed medians (is the robust tuning lower beyond the seed spread?) and the
        ratio of the centres, robust over nominal.
    """
    robust = procedures.get("robust")
    if robust is None:
        return []
    rows = []
    for kind in robust.kinds():
        for other in ("matched", "deployable", "paper"):
            if other not in procedures or kind not in procedures[other].tunings:
                continue
            for sample in ("study", "wide"):
                mine = seed_medians(_sample_of(robust, sample).mrse[kind])
                theirs = seed_medians(_sample_of(procedures[other], sample).mrse[kind])
                comparison = compare(mine, theirs)
                with np.errstate(invalid="ignore", divide="ignore"):
                    ratio = comparison.lower.centre / comparison.higher.centre
                rows.append({"kind": kind, "against": other, "sample": sample,
                             "ratio": ratio, **comparison.to_dict(), "text": comparison.text()})
    return rows


def measurement_medians(runs, kind: str) -> dict[str, np.ndarray]:
    """Return the median over the seeds of one kind's measures at every sensor level.

    Parameters
    ----------
    runs : SensorRuns
        The measurement runs of one procedure (:mod:`.experiments`).
    kind : str
        Kind name.

    Returns
    -------
    dict of str to ndarray, shape (levels,)
        ``"mrse"`` (rad; +inf when half the seeds or more failed), ``"total_variation_v"``
        and ``"reversals"`` (the larger motor's, V and count): each seed's mean over the
        noise realisations, then the median over the seeds.
    """
    effort = runs.seed_effort(kind)
    values = {"mrse": runs.seed_mrse(kind), **effort}
    return {name: np.median(np.where(np.isfinite(v), v, np.inf), axis=0)
            for name, v in values.items()}


def measurement_dict(results: StudyResults) -> dict[str, Any]:
    """Return the measurement section, JSON-ready (``results.json["measurement"]``).

    Returns
    -------
    dict
        ``"settings"`` (noise sizes, realisations, seed), ``"levels"`` (each level's
        label, link noise and sensor settings), per procedure (``"procedures"``) its
        title, kinds, the raw arrays per seed, level and realisation, the per-seed
        values (mean over the realisations), the medians over the seeds and the claim
        of rule 13; ``"verdicts"``: procedure to verdict. Empty without the section.
    """
    if not results.measurement:
        return {}
    first = next(iter(results.measurement.values())).runs
    entries = {}
    for name, item in results.measurement.items():
        runs = item.runs
        kinds = runs.kinds()
        entries[name] = {
            "title": item.title, "kinds": list(kinds),
            "mrse": dict(runs.mrse), "total_variation_v": dict(runs.total_variation_v),
            "reversals": dict(runs.reversals),
            "seed_mrse": {k: runs.seed_mrse(k) for k in kinds},
            "degradation": {k: rules.degradation(runs.seed_mrse(k)) for k in kinds},
            "medians": {k: measurement_medians(runs, k) for k in kinds},
            "claim": None if item.claim is None else item.claim.to_dict(),
        }
    return {"settings": results.settings.measurement.to_dict(),
            "levels": [{"label": label, "link_noise_rad": noise, "sensors": sensors.to_dict()}
                       for label, noise, sensors in zip(first.labels, first.noise_rad,
                                                        first.sensors, strict=True)],
            "noise_seeds": list(first.noise_seeds),
            "procedures": entries,
            "verdicts": {name: None if item.claim is None else item.claim.verdict
                         for name, item in results.measurement.items()}}


def _sample_of(procedure, sample: str):
    return procedure.monte_carlo if sample == "study" else procedure.wide


def procedures_dict(results: StudyResults) -> dict[str, Any]:
    """Return the tuning procedures side by side, JSON-ready (``results.json["procedures"]``).

    Parameters
    ----------
    results : StudyResults
        The study.

    Returns
    -------
    dict
        Per procedure: its title, feed-forward, swarm and objective, kinds, tunings,
        best seeds, the nominal set point (with the voltages' total variation and
        reversals), Table 5, Simulation 5, both Monte-Carlo samples and its claims;
        ``"verdicts"``: claim
        key to procedure to verdict; ``"robust_vs_nominal"``:
        :func:`robust_comparisons`; ``"wide_sample"``: what the second sample draws.
    """
    settings = results.settings
    robustness = settings.robustness
    entries = {}
    for name, procedure in results.procedures.items():
        kinds = procedure.kinds()
        entries[name] = {
            "title": procedure.title,
            "feedforward": procedure.feedforward,
            "tuning": None if procedure.tuning is None else procedure.tuning.to_dict(),
            "objective": (None if procedure.tuning is None
                          else procedure.tuning.make_objective().to_dict()),
            "kinds": list(kinds),
            "tunings": {k: [_tuning_record(t) for t in procedure.tunings[k]] for k in kinds},
            "best_seed": {k: procedure.best[k].seed for k in kinds},
            "best_index": {k: procedure.best_index(k) for k in kinds},
            "setpoint": {k: {**_runs_record(procedure.setpoint[k]),
                             "effort": procedure_effort(procedure.setpoint[k])}
                         for k in kinds},
            "table5": {k: {"mrse": procedure.table5[k],
                           "summary": [summarise(procedure.table5[k][:, j]).to_dict()
                                       for j in range(len(settings.table5_amplitudes_v))]}
                       for k in kinds},
            "sim5": {f"{d:g}": {k: _runs_record(procedure.sim5[d][k]) for k in kinds}
                     for d in settings.delays_s},
            "monte_carlo": _sample_record(procedure.monte_carlo),
            "wide": _sample_record(procedure.wide),
            "claims": [c.to_dict() for c in procedure.claims],
        }
    keys = list(dict.fromkeys(c.key for p in results.procedures.values() for c in p.claims))
    verdicts = {key: {name: next((c.verdict for c in p.claims if c.key == key), None)
                      for name, p in results.procedures.items()} for key in keys}
    return {"procedures": entries, "verdicts": verdicts,
            "robust_vs_nominal": robust_comparisons(results.procedures),
            "wide_sample": {"fields": list(WIDE_FIELDS), "draws": robustness.draws,
                            "spread": robustness.spread,
                            "seed": robustness.seed + WIDE_SEED_OFFSET}}


def machine_facts() -> dict[str, Any]:
    """Return what the machine and the software that ran the study are, as measured.

    The wall times of a run mean little without them, and the report states only
    what was measured here, never a description of the machine written in advance.

    Returns
    -------
    dict
        ``cpu_count``: logical CPUs the operating system reports (``os.cpu_count()``,
        None when it cannot tell); ``platform``: ``platform.platform()``;
        ``python_version``, ``numpy_version``, ``numba_version`` and
        ``mujoco_version``: the versions that ran.
    """
    from flexjoint_mj import _gl

    _gl.import_mujoco()
    import mujoco
    import numba

    return {"cpu_count": os.cpu_count(), "platform": platform.platform(),
            "python_version": platform.python_version(), "numpy_version": np.__version__,
            "numba_version": numba.__version__, "mujoco_version": mujoco.__version__}


def results_dict(results: StudyResults, *, figures: Sequence[Mapping[str, str]] = (),
                 videos: Sequence[Mapping[str, str]] = (), wall_s: float = math.nan,
                 command: str = "") -> dict[str, Any]:
    """Return every number of the study as a JSON-ready dict (what ``results.json`` holds).

    Parameters
    ----------
    results : StudyResults
        The study.
    figures, videos : sequence of mapping
        ``{"file", "caption"}`` of each figure and video written.
    wall_s : float
        Wall time of the whole run, s.
    command : str
        The command line that ran it.

    Returns
    -------
    dict
    """
    settings = results.settings
    kinds = kinds_in(results)
    sample = results.monte_carlo
    gaps = [c.relative_gap for c in results.crosschecks if math.isfinite(c.relative_gap)]
    payload = {
        "meta": {
            "title": "Reproduction of 'Type-2 Fuzzy Control for a Flexible-joint Robot Using "
                     "Voltage Control Strategy'",
            "quick": settings.quick, "command": command, "version": __version__,
            "date": datetime.datetime.now().isoformat(timespec="seconds"),
            "wall_seconds": wall_s, "stage_seconds": dict(results.timings),
            "machine": machine_facts(),
            "tunings_from_cache": sum(t.source == "cache" for items in results.tunings.values()
                                      for t in items),
            "swarm_seconds_recorded": sum(t.wall_s for items in results.tunings.values()
                                          for t in items if math.isfinite(t.wall_s)),
            "settings": settings.to_dict(),
            "plant": "twin (analytic model, adaptive IMEX ARK3(2)4L[2]SA, voltage held 1 ms) "
            "unless stated" if _integrator(settings) == "ark" else "twin (analytic model, "
            "RK4 0.5 ms, voltage held 1 ms) unless stated",
            "integrator": _integrator(settings),
            "plant_params": settings.plant.to_dict(),
            "plant_file": settings.plant_file,
        },
        "kinds": {k: {"controller": study_kind(k).controller,
                      "gravity_compensation": study_kind(k).gravity_compensation,
                      "title": study_kind(k).title} for k in kinds},
        "tunings": {k: [_tuning_record(t) for t in results.tunings[k]] for k in kinds},
        "best_seed": {k: results.best[k].seed for k in kinds},
        "best_index": {k: results.best_index(k) for k in kinds},
        "sim1": {r: {k: _runs_record(v) for k, v in per.items()}
                 for r, per in results.sim1.items()},
        "sim2": {r: {k: _runs_record(v) for k, v in per.items()}
                 for r, per in results.sim2.items()},
        "sim3": {s: {k: _runs_record(results.sim3[s][k]) for k in kinds}
                 for s in results.sim3},
        "added_scenario": _added_scenario(results),
        "table5": {
            "amplitudes_v": settings.table5_amplitudes_v,
            "paper": rules.PAPER_TABLE5,
            **{k: {"seeds": [t.seed for t in results.tunings[k]], "mrse": results.table5[k],
                   "summary": [summarise(results.table5[k][:, j]).to_dict()
                               for j in range(len(settings.table5_amplitudes_v))]}
               for k in kinds},
        },
        "sim5": {f"{d:g}": {k: _runs_record(results.sim5[d][k]) for k in kinds}
                 for d in settings.delays_s},
        "fair_comparison": {
            "budget": {"particles": None if settings.quick else settings.tuning.particles,
                       "iterations": None if settings.quick else settings.tuning.iterations,
                       "evaluations": {k: [t.evaluations for t in results.tunings[k]]
                                       for k in kinds}},
            "tuning_cost": {k: summarise([t.cost for t in results.tunings[k]]).to_dict()
                            for k in kinds},
            "setpoint_mrse": {k: summarise(results.sim3["setpoint"][k].mrse).to_dict()
                              for k in kinds},
            "pairwise": _pairwise(results),
        },
        "robustness": {
            "monte_carlo": {
                "draws": len(sample.plants), "spread": settings.robustness.spread,
                "seed": settings.robustness.seed, "fields": PERTURBED_FIELDS,
                "factors": sample.factors, "nominal": dict(sample.nominal),
                "mrse": dict(sample.mrse),
                "pooled": {k: {**summarise(v).to_dict(), **_percentiles(v)}
                           for k, v in sample.mrse.items()},
                "seed_medians": {k: seed_medians(v) for k, v in sample.mrse.items()},
                "pairwise": _pairwise_of({k: seed_medians(v) for k, v in sample.mrse.items()}),
            },
            "grid": {"amplitudes_v": settings.robustness.amplitudes_v,
                     "delays_s": settings.robustness.delays_s, "mrse": dict(results.grid),
                     "centre": {k: grid_centres(v) for k, v in results.grid.items()},
                     "it2_minus_t1": grid_difference(results.grid)},
            "mujoco_crosscheck": [c.__dict__ for c in results.crosschecks],
            "largest_relative_gap": max(gaps) if gaps else None,
            "scenario_crosscheck": [c.__dict__ for c in results.scenario_checks],
            "largest_scenario_gap": _largest_scenario_gaps(results),
        },
        "claims": [c.to_dict() for c in results.claims],
        "procedures": procedures_dict(results),
        "measurement": measurement_dict(results),
        "verdict_counts": {v: sum(c.verdict == v for c in results.claims)
                           for v in rules.VERDICTS},
        "figures": list(figures),
        "videos": list(videos),
    }
    return clean(payload)


def _integrator(settings) -> str:
    """The twin's integrator for the study's plant."""
    from flexjoint_mj.integration import resolve_integrator

    return resolve_integrator("auto", settings.plant.coulomb_eps)
