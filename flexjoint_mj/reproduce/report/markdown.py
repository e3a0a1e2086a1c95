"""The Markdown report: its fifteen sections and the assembly of ``report.md``.

:func:`report_markdown` writes the paper's values beside ours, section by section
(:data:`SECTIONS`), with a verdict per claim; the numbers come from
:mod:`.analysis` and from the ``results.json`` payload that
:func:`~.analysis.results_dict` built, so the report says what the JSON holds.
Pure: it returns the text, the caller writes the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flexjoint_mj.reproduce import claims as rules
from flexjoint_mj.reproduce.report.analysis import (
    added_scenarios,
    format_number,
    grid_difference,
    measurement_medians,
    procedure_effort,
    search_box_walls,
    seed_medians,
)
from flexjoint_mj.reproduce.settings import (
    DEPLOYABLE_FEEDFORWARD,
    PAPER_FEEDFORWARD,
    STUDY_KINDS,
    study_kind,
)
from flexjoint_mj.reproduce.statistics import compare, summarise
from flexjoint_mj.reproduce.study import TRACKED_SCENARIOS, StudyResults, kinds_in

__all__ = ["report_markdown", "SECTIONS"]

SECTIONS = (
    "Summary of the claims",
    "How the study was run",
    "Simulation 1: set point with the Table 3 gains",
    "Simulation 2: tracking with the Table 3 gains",
    "Simulation 3: PSO tuning",
    "Fair comparison over seeds",
    "Simulation 4: Table 5, pulse disturbance",
    "Simulation 5: feedback delay",
    "Baselines: PD and PD with gravity compensation",
    "Robustness beyond the paper",
    "Two tuning procedures side by side",
    "Measurement uncertainty: encoder counts, estimated speed, noise",
    "What cannot be compared",
    "Videos",
    "Re-deriving a number",
)
"""The report's second-level headings, in order (every run has all of them)."""


def _ms(values: Any, digits: int = 4) -> str:
    """Format the seed mean ± std of values (the single value for one seed)."""
    return summarise(values).text(digits)


def _count(values: Any) -> str:
    """Format counts (sign changes) as the seed mean ± std, whole numbers for one seed."""
    summary = summarise(values)
    if summary.failed:
        return summary.text()
    if summary.n == 1:
        return f"{summary.mean:.0f}"
    return f"{summary.mean:.1f} ± {summary.std:.1f}"


def _pair_text(values: Any, digits: int = 4) -> str:
    values = np.asarray(values, dtype=float)
    return " / ".join(format_number(v, digits) for v in values)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def line(cells: Sequence[Any]) -> str:
        # A bare | would end the cell (|e| in a header, say); GitHub's Markdown takes \|.
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    return "\n".join([line(header), "|" + "---|" * len(header)] + [line(row) for row in rows])


def _figure_md(figures: Sequence[Mapping[str, str]], key: str) -> str:
    for figure in figures:
        if figure["key"] == key:
            return f"![{figure['caption']}]({figure['file']})\n\n*{figure['caption']}.*"
    return ""


def _summary_section(results: StudyResults, payload: Mapping[str, Any]) -> list[str]:
    counts = payload["verdict_counts"]
    rows = [[str(i), f"{c.claim} ({c.source})", c.paper, c.ours, f"**{c.verdict}**", c.reason]
            for i, c in enumerate(results.claims, start=1)]
    return [
        f"Of {len(results.claims)} claims: {counts[rules.REPRODUCED]} reproduced, "
        f"{counts[rules.PARTLY]} partly, {counts[rules.NOT_REPRODUCED]} not reproduced. "
        "The verdict rules are code (`flexjoint_mj/reproduce/claims.py`), written and tested "
        "before the study was run; the paper's absolute numbers are shown but judged only "
        "where they can be compared (see *What cannot be compared*).",
        "",
        _table(["#", "Claim (where)", "Paper", "Ours", "Verdict", "Why"], rows),
        "",
        "Measured beyond the claims (numbers from the sections below; seed statistics as in "
        "*Fair comparison over seeds*):",
        "",
    ] + [f"- {line}" for line in _findings(results)]


def _lowest(values: Mapping[str, Any]) -> str:
    """Say which kind is lowest, and whether it beats the runner-up beyond the seed spread."""
    centres = {k: summarise(v).centre for k, v in values.items()}
    ranked = sorted(centres, key=centres.get)
    first = ranked[0]
    text = f"lowest {study_kind(first).title} ({format_number(centres[first])} rad)"
    if len(ranked) > 1:
        second = ranked[1]
        comparison = compare(values[first], values[second])
        verdict = "beyond" if comparison.significant else "within"
        text += (f", then {study_kind(second).title} ({format_number(centres[second])} rad; "
                 f"{comparison.text()}: {verdict} the seed spread)")
    return text


def _findings(results: StudyResults) -> list[str]:
    """Data-driven statements: who is lowest where, chattering, robustness, walls."""
    kinds = kinds_in(results)
    title = {k: study_kind(k).title for k in kinds}
    lines = []
    setpoint = {k: results.sim3["setpoint"][k].mrse for k in kinds}
    lines.append(f"Nominal set point (the tuning cost), seed-mean MRSE: {_lowest(setpoint)}.")
    medians = {k: seed_medians(results.monte_carlo.mrse[k]) for k in kinds}
    growth = {k: summarise(medians[k]).centre / summarise(results.monte_carlo.nominal[k]).centre
              for k in kinds}
    ratios = ", ".join(f"×{format_number(growth[k], 2)} ({title[k]})" for k in kinds)
    lines.append(f"Parameter error (±{100 * results.settings.robustness.spread:g} % on m, K, R, "
                 f"Km), per-seed median MRSE: {_lowest(medians)}; from the paper's plant the "
                 f"median grows {ratios}.")
    for amplitude in results.settings.table5_amplitudes_v[-1:]:
        column = list(results.settings.table5_amplitudes_v).index(amplitude)
        lines.append(f"Set point with the {amplitude:g} V pulse disturbance: "
                     + _lowest({k: results.table5[k][:, column] for k in kinds}) + ".")
    delay = results.settings.delays_s[-1]
    lines.append(f"Set point with the {delay:g} s delay: "
                 + _lowest({k: results.sim5[delay][k].mrse for k in kinds}) + ".")
    reversals = {k: np.sum(results.sim3["setpoint"][k].metric("voltage_sign_changes"), axis=-1)
                 for k in kinds}
    lines.append("Chattering on the nominal set point (voltage reversals in 10 s, summed over the "
                 "motors, seed mean and worst seed): " + ", ".join(
                     f"{title[k]} {_count(v)} (worst {_count(np.max(v))})"
                     for k, v in reversals.items())
                 + "; the MRSE cost does not penalise it.")
    walls = sum(bool(search_box_walls(t)) for k in kinds for t in results.tunings[k])
    total = sum(len(results.tunings[k]) for k in kinds)
    lines.append(f"{walls} of {total} tuned seeds ended with at least one coordinate on a wall of "
                 "the search box (listed in *Simulation 3*).")
    return lines + _measurement_findings(results)


def _measurement_findings(results: StudyResults) -> list[str]:
    """One statement per procedure of the measurement section: rule 13 and the baselines."""
    lines = []
    for name, item in results.measurement.items():
        runs = item.runs
        grown = {k: rules.degradation(runs.seed_mrse(k))[:, -1] for k in runs.kinds()}
        text = (f"Measurement uncertainty ({name} procedure), MRSE growth from ideal sensors "
                f"to {runs.labels[-1]}: {_lowest(grown)}")
        if item.claim is not None:
            text += f"; rule 13 (IT2 degrades less than T1): **{item.claim.verdict}**"
        lines.append(text + ".")
    return lines


def _machine_line(machine: Mapping[str, Any]) -> str:
    """Say what ran the study, from the facts :func:`~.analysis.machine_facts` measured."""
    cpus = machine["cpu_count"]
    cpu_text = "an unknown number of" if cpus is None else str(cpus)
    return (f"- Machine: {cpu_text} logical CPUs (`os.cpu_count()`), {machine['platform']}; "
            f"Python {machine['python_version']}, numpy {machine['numpy_version']}, "
            f"numba {machine['numba_version']}, MuJoCo {machine['mujoco_version']}.")


def _override_line(results: StudyResults) -> str | None:
    """Say what ``--feedforward`` changed, or None when it was not given."""
    settings = results.settings
    mode = settings.feedforward_override
    if mode is None:
        return None
    shipped = (" (the shipped files of this quick run were tuned without one and run with "
               "it, as `simulate --feedforward` runs a file)"
               if settings.quick and mode != PAPER_FEEDFORWARD else "")
    return (f"- Feed-forward: `--feedforward {mode}` in place of each procedure's own (the "
            f"paper's {PAPER_FEEDFORWARD}, the second procedures' {DEPLOYABLE_FEEDFORWARD}): "
            f"every tuning and every run of this report, the Table 3 presets of Simulations "
            f"1 and 2 included, has feed-forward `{mode}`{shipped}; the tunings' cache "
            "identity records it.")


def _gravity_note(results: StudyResults) -> str:
    """Say why the gravity-compensated PD is missing, or "" when it is there."""
    settings = results.settings
    left_out = [k.title for k in STUDY_KINDS
                if k.gravity_compensation and k not in settings.paper_kinds()]
    if not left_out:
        return ""
    return (f"{' and '.join(left_out)} is left out of this run (`--feedforward "
            f"{settings.paper_feedforward}`): the flatness feed-forward already holds the "
            "static gravity voltage of the reference, so compensating it as well would apply "
            "it twice, and PD with the feed-forward is the plain PD baseline.")


def _kinds_line(results: StudyResults) -> str:
    note = _gravity_note(results)
    if not note:
        return ("- Kinds: T1 and IT2 fuzzy (30 and 42 tuned values), PD (4 gains) and PD with "
                "gravity compensation (4 gains plus the static gravity voltage of the "
                "reference).")
    return f"- Kinds: T1 and IT2 fuzzy (30 and 42 tuned values) and PD (4 gains). {note}"


def _setup_section(results: StudyResults, meta: Mapping[str, Any]) -> list[str]:
    settings = results.settings
    wall_s = meta["wall_seconds"]
    lines = [f"- Command: `{meta['command']}`; flexjoint_mj {meta['version']}; "
             f"{meta['date'][:10]}.",
             f"- Wall time of this run: **{wall_s:.0f} s** ({wall_s / 60:.1f} min); per stage: "
             + ", ".join(f"{k} {v:.0f} s" for k, v in results.timings.items()) + ".",
             _machine_line(meta["machine"])]
    cached = [t for items in results.tunings.values() for t in items if t.source == "cache"]
    if cached:
        recorded = sum(t.wall_s for t in cached if math.isfinite(t.wall_s))
        lines.append(f"- {len(cached)} of {sum(map(len, results.tunings.values()))} tunings "
                     f"came from the cache of an earlier run; their swarms took {recorded:.0f} s "
                     "when they ran, not counted in this run's wall time.")
    if settings.quick:
        lines.append("- Tuning: none for the paper procedure (quick run); the shipped files "
                     "`flexjoint_mj/data/tuned/paper/<kind>.json` stand in as one seed per kind.")
    else:
        tuning = settings.tuning
        lines.append(f"- Tuning: PSO with constriction (c1 = c2 = {tuning.c1:g}), "
                     f"{tuning.particles} particles x {tuning.iterations} iterations = "
                     f"{tuning.evaluations} closed-loop runs per tuning, seeds 0-"
                     f"{tuning.seeds - 1} for every kind, cost = set-point MRSE (eq. 22) on "
                     "the twin; the same budget for every kind.")
    if settings.procedures:
        lines.append("- Second procedures (*Two tuning procedures side by side*): "
                     + "; ".join(f"{p.name}, {', '.join(p.kinds)}, {p.tuning.seeds} seed(s) "
                                 f"at {p.tuning.particles} x {p.tuning.iterations}"
                                 + (f" on {p.tuning.draws} plant draws" if p.tuning.draws else "")
                                 for p in settings.procedures) + ".")
    override = _override_line(results)
    if override is not None:
        lines.append(override)
    lines += [
        ("- Plant: the paper's (Tables 1-2, Km = Kb)" if settings.plant_file is None else
         f"- Plant: `{settings.plant_file}` (fields it leaves out keep the paper's values)")
        + ", simulated by the batched twin (analytic model, "
        + ("adaptive IMEX ARK3(2)4L[2]SA" if meta.get("integrator") == "ark"
           else "RK4 at 0.5 ms")
        + ", voltage held over each 1 ms control period); the Monte-Carlo sample is "
        "cross-checked on MuJoCo.",
        "- Scenarios: `setpoint` 1 rad on both joints from rest, 10 s (the paper's value is "
        "lost); `tracking` smooth rest-to-rest moves with holds, four derivatives zero at "
        "every knot (stands in for the lost Fig. 7); "
        "`sine` eq. 59. Disturbance: the paper's pulse train (period 2 s, from 0.7 s, 30 % "
        "width) added to both motor voltages before the ±40 V limit.",
        "- Metrics: MRSE eq. 22 over all samples; overshoot as % of the step, on set points "
        "only (a planned move is not an overshoot); steady-state "
        "error = mean |e| over the last second; *voltage reversals* = sign changes of the "
        "applied voltage (dead band 0.1 V), the chattering measure; *oscillation* = sign "
        "changes of the velocity error (dead band 0.01 rad/s).",
        _kinds_line(results),
    ]
    return lines


def _preset_rows(per_reading: Mapping[str, Mapping[str, Any]], columns) -> list[list[str]]:
    rows = []
    for reading, per_kind in per_reading.items():
        for kind in ("t1", "it2"):
            runs = per_kind[kind]
            rows.append([reading, kind.upper()] + [pick(runs) for _, pick in columns])
    return rows


def _preset_section(per_reading, intro: str, columns, figures, figure_key: str) -> list[str]:
    return [intro, "", _table(["reading", "kind"] + [c for c, _ in columns],
                              _preset_rows(per_reading, columns)),
            "", _figure_md(figures, f"{figure_key}-{rules.LITERAL}"),
            "", _figure_md(figures, f"{figure_key}-{rules.ALTERNATIVE}")]


def _sim1_section(results: StudyResults, figures) -> list[str]:
    columns = [
        ("MRSE (rad)", lambda r: format_number(r.mrse[0])),
        ("overshoot j1 / j2 (%)", lambda r: _pair_text(r.metric("overshoot")[0], 3)),
        ("steady-state |e| j1 / j2 (rad)",
         lambda r: _pair_text(r.metric("steady_state_error")[0], 3)),
        ("voltage reversals j1 / j2", lambda r: _pair_text(r.metric("voltage_sign_changes")[0])),
        ("peak |u| (V)", lambda r: _pair_text(r.metric("peak_voltage")[0], 3)),
    ]
    intro = ("The Table 3 scaling factors with the default membership functions (the paper's "
             "Figs. 4-5 are lost), read literally (eq. 31, x = [k1 z1, k2 z2]) and as x2 = z2/k2, "
             "the only other reading that converged when the readings were tried "
             "(docs/paper-corrections.md). The "
             "paper reports IT2 somewhat better than T1 and responses that overshoot with zero "
             "steady-state error.")
    return _preset_section(results.sim1, intro, columns, figures, "fig8")


def _sim2_section(results: StudyResults, figures) -> list[str]:
    columns = [
        ("max |e| j1 / j2 (rad)", lambda r: _pair_text(r.metric("max_abs_error")[0], 3)),
        ("paper max |e| (rad)", lambda r: _pair_text(rules.PAPER_SIM2_MAX_ERROR[r.kind], 3)),
        ("MRSE (rad)", lambda r: format_number(r.mrse[0])),
        ("peak |u| j1 / j2 (V)", lambda r: _pair_text(r.metric("peak_voltage")[0], 3)),
        ("voltage reversals j1 / j2", lambda r: _pair_text(r.metric("voltage_sign_changes")[0])),
    ]
    intro = ("The same presets on the tracking scenario (our stand-in for the lost Fig. 7). The "
             "paper reports max errors of about 0.02 rad and voltages within the limits, "
             "without chattering or change of polarity.")
    return _preset_section(results.sim2, intro, columns, figures, "fig9")


def _gains_rows(results: StudyResults) -> list[list[str]]:
    table4 = {"t1": ((0.0021, 35.04, 103.5), (0.0017, 33.86, 99.67)),  # Table 4, T1FLC
              "it2": ((0.0022, 36.67, 129.67), (0.0018, 37.08, 120.89))}  # Table 4, IT2FLC
    rows = []
    for kind in ("t1", "it2"):
        best = results.best[kind]
        for j, joint in enumerate(best.controller.joints):
            rows.append([kind.upper(), str(best.seed), f"{j + 1}", format_number(joint.k1),
                         format_number(joint.k2), format_number(joint.k0),
                         " / ".join(f"{v:g}" for v in table4[kind][j])])
    return rows


def _sim3_section(results: StudyResults, figures) -> list[str]:
    kinds = kinds_in(results)
    rows = []
    for kind in kinds:
        setpoint, tracking, sine = (results.sim3[s][kind] for s in TRACKED_SCENARIOS)
        tracking_error = tracking.metric("max_abs_error")
        rows.append([
            study_kind(kind).title, _ms(setpoint.mrse), _ms(tracking.mrse),
            f"{_ms(tracking_error[:, 0], 3)} / {_ms(tracking_error[:, 1], 3)}",
            _pair_text(rules.PAPER_SIM3_MAX_ERROR[kind], 3) if kind in
            rules.PAPER_SIM3_MAX_ERROR else "—",
            _ms(sine.mrse),
            " / ".join(_ms(sine.metric("steady_state_error")[:, j], 3) for j in range(2))])
    pd_rows = []
    for kind in ("pd", "pd-gravity"):
        if kind in results.best:
            vector = results.best[kind].controller.to_vector()
            pd_rows.append([study_kind(kind).title, str(results.best[kind].seed),
                            " / ".join(format_number(v) for v in vector)])
    lines = [
        "Every kind tuned by the same swarm on the set point's MRSE, then every tuned seed run "
        "on the set point, the tracking scenario and eq. 59 (mean ± std over seeds). Eq. 59 "
        "starts 1 rad off its reference, so its max |e| is 1 rad for every controller; the "
        "error over its last second says how well the sine is followed.",
        "",
        _table(["kind", "set-point MRSE (rad)", "tracking MRSE (rad)",
                "tracking max |e| j1 / j2 (rad)", "paper (optimised)", "sine MRSE (rad)",
                "sine mean |e| over the last second j1 / j2 (rad)"], rows),
        "",
        "Scaling factors of the best tuned fuzzy controllers beside the paper's Table 4 "
        "(ours are searched on a log scale over 1e-3 to 1e3, docs/controllers.md):",
        "",
        _table(["kind", "seed", "joint", "k1 (1/rad)", "k2 (s/rad)", "k0 (V)",
                "Table 4 k1 / k2 / k0"], _gains_rows(results)),
    ]
    if pd_rows:
        lines += ["", _table(["baseline", "seed", "kp1 / kd1 / kp2 / kd2 (V/rad, V·s/rad)"],
                             pd_rows)]
    effort_rows = []
    for kind in kinds:
        cells = [study_kind(kind).title]
        for scenario in ("setpoint", "tracking"):
            runs = results.sim3[scenario][kind]
            reversals = np.sum(runs.metric("voltage_sign_changes"), axis=-1)
            cells += [_count(reversals), _count(np.max(reversals)),
                      _ms(np.max(runs.metric("rms_voltage"), axis=-1), 3)]
        effort_rows.append(cells)
    lines += [
        "",
        "Control effort of the tuned seeds: voltage reversals (sign changes of the applied "
        "voltage, dead band 0.1 V, summed over the motors: the chattering measure) and the "
        "larger motor's RMS voltage. The cost (MRSE) does not penalise either.",
        "",
        _table(["kind", "set-point reversals", "worst seed", "set-point RMS u (V)",
                "tracking reversals", "worst seed", "tracking RMS u (V)"], effort_rows),
        "",
        "Coordinates of the search box on which a tuned seed ended (a wall of the box: the "
        "optimum may lie beyond it):",
        "",
        _table(["kind", "seed", "coordinates on a wall"], _wall_rows(results)),
    ]
    for name in added_scenarios(results):
        lines += ["", *_added_scenario_lines(results, name)]
    for key in ("fig11", "fig12", "fig13", "fig14", "fig15", "fig16"):
        lines += ["", _figure_md(figures, key)]
    return lines


def _added_scenario_lines(results: StudyResults, name: str) -> list[str]:
    """The table of every tuned seed on the scenario ``--scenario`` added."""
    rows = []
    for kind in kinds_in(results):
        runs = results.sim3[name][kind]
        error = runs.metric("max_abs_error")
        reversals = np.sum(runs.metric("voltage_sign_changes"), axis=-1)
        rows.append([study_kind(kind).title, _ms(runs.mrse),
                     f"{_ms(error[:, 0], 3)} / {_ms(error[:, 1], 3)}", _count(reversals),
                     _ms(np.max(runs.metric("rms_voltage"), axis=-1), 3)])
    return [f"The same tuned seeds on `{name}` (`--scenario {results.settings.scenario}`; "
            "not a scenario of the paper; mean ± std over seeds):", "",
            _table(["kind", "MRSE (rad)", "max |e| j1 / j2 (rad)", "voltage reversals",
                    "RMS u (V)"], rows)]


def _wall_rows(results: StudyResults) -> list[list[str]]:
    rows = []
    for kind in kinds_in(results):
        for tuning in results.tunings[kind]:
            walls = search_box_walls(tuning)
            if walls:
                rows.append([study_kind(kind).title, str(tuning.seed), ", ".join(walls)])
    return rows or [["—", "—", "none"]]


def _pair_rows(pairs: Sequence[Mapping[str, Any]]) -> list[list[str]]:
    return [[f"{study_kind(p['kind_lower']).title} < {study_kind(p['kind_higher']).title}",
             format_number(p["difference"]), p["text"],
             "yes" if p["significant"] else ("sign right, no" if p["sign_right"] else "no")]
            for p in pairs]


def _fair_section(results: StudyResults, payload: Mapping[str, Any]) -> list[str]:
    kinds = kinds_in(results)
    rows = []
    for kind in kinds:
        tunings = results.tunings[kind]
        costs = summarise([t.cost for t in tunings])
        walls = [t.wall_s for t in tunings if math.isfinite(t.wall_s)]
        rows.append([study_kind(kind).title, str(costs.n),
                     str(sorted({t.evaluations for t in tunings})).strip("[]"),
                     costs.text(), format_number(costs.minimum), format_number(costs.maximum),
                     format_number(float(np.mean(walls)), 3) if walls else "—"])
    pair_rows = _pair_rows(payload["fair_comparison"]["pairwise"])
    lines = [
        "Tuning is random, so each kind is tuned from several seeds with the same budget and "
        "compared by the spread over seeds (Welch t-test, two-sided, p < 0.05; "
        "`flexjoint_mj/reproduce/statistics.py`).",
        "",
        _table(["kind", "seeds", "evaluations per tuning", "best cost mean ± std (rad)",
                "min (rad)", "max (rad)", "seconds per tuning"], rows),
        "",
        "Set-point MRSE of the tuned seeds, pairwise: is the first kind lower by more than the "
        "seed-to-seed spread?",
        "",
        _table(["comparison", "difference of means (rad)", "test", "beyond the spread"],
               pair_rows),
    ]
    if results.settings.quick:
        lines += ["", "Quick run: one shipped file per kind, so there is no seed spread and "
                  "no test; see a full run's report for the statistics."]
    return lines


def _table5_section(results: StudyResults, figures) -> list[str]:
    amplitudes = results.settings.table5_amplitudes_v
    kinds = kinds_in(results)
    paper = {a: j for j, a in enumerate(rules.PAPER_TABLE5_AMPLITUDES_V)}
    rows = []
    for j, amplitude in enumerate(amplitudes):
        k = paper.get(amplitude)
        comparison = compare(results.table5["it2"][:, j], results.table5["t1"][:, j])
        rows.append([f"{amplitude:g}",
                     f"{rules.PAPER_TABLE5['t1'][k]:g}" if k is not None else "—",
                     f"{rules.PAPER_TABLE5['it2'][k]:g}" if k is not None else "—"]
                    + [_ms(results.table5[kind][:, j]) for kind in kinds]
                    + [format_number(-comparison.difference), comparison.text()])
    relative = []
    for kind in kinds:
        values = results.table5[kind]
        with np.errstate(invalid="ignore", divide="ignore"):
            relative.append(_ms(100.0 * (values[:, -1] / values[:, 0] - 1.0), 3))
    paper_rel = [100.0 * (rules.PAPER_TABLE5[k][-1] / rules.PAPER_TABLE5[k][0] - 1.0)
                 for k in ("t1", "it2")]
    rows.append([f"{amplitudes[0]:g} → {amplitudes[-1]:g}: change (%)",
                 f"{paper_rel[0]:+.1f}", f"{paper_rel[1]:+.1f}"] + relative + ["", ""])
    return [
        "Every tuned seed on the set point with the pulse disturbance of amplitude A on both "
        "motors (mean ± std over seeds, rad). The paper's MRSE of 0.19 against tracking "
        "errors below 0.01 rad says Table 5 was measured on a run with a large transient, "
        "most likely the set point; ours is, too.",
        "",
        _table(["A (V)", "paper T1", "paper IT2"] + [f"ours {study_kind(k).title}" for k in kinds]
               + ["IT2 − T1 (rad)", "test"], rows),
        "",
        "Per seed (MRSE, rad, at A = " + ", ".join(f"{a:g}" for a in amplitudes) + " V), so "
        "that a seed far from the others is seen:",
        "",
        _table(["kind", "seed", "MRSE per amplitude (rad)"],
               [[study_kind(kind).title, str(t.seed), _pair_text(results.table5[kind][i])]
                for kind in kinds for i, t in enumerate(results.tunings[kind])]),
        "",
        _figure_md(figures, "table5"),
    ]


def _sim5_section(results: StudyResults, figures) -> list[str]:
    rows = []
    for delay in results.settings.delays_s:
        for kind in kinds_in(results):
            runs = results.sim5[delay][kind]
            rows.append([f"{delay:g}", study_kind(kind).title, _ms(runs.mrse),
                         _ms(np.max(runs.metric("overshoot"), axis=-1), 3),
                         _count(np.sum(runs.metric("oscillation"), axis=-1)),
                         _count(np.sum(runs.metric("voltage_sign_changes"), axis=-1)),
                         str(int(np.count_nonzero(runs.failed)))])
    return [
        "Transport delay in the feedback (measured angles and speeds), every tuned seed on "
        "the set point (mean ± std over seeds). Overshoot: the larger joint's, % of the step; "
        "oscillation and voltage reversals: summed over the joints.",
        "",
        _table(["delay (s)", "kind", "MRSE (rad)", "overshoot (%)", "oscillation",
                "voltage reversals", "failed runs"], rows),
        "",
        _figure_md(figures, "fig17"),
        "",
        _figure_md(figures, "fig18"),
    ]


def _baselines_section(results: StudyResults) -> list[str]:
    kinds = kinds_in(results)
    amplitudes = results.settings.table5_amplitudes_v
    delays = results.settings.delays_s
    header = (["kind"] + [f"{s} MRSE" for s in TRACKED_SCENARIOS]
              + [f"set point, A = {amplitudes[-1]:g} V", f"set point, delay {delays[-1]:g} s",
                 "Monte-Carlo median"])
    rows = []
    for kind in kinds:
        mrse = results.monte_carlo.mrse[kind]
        rows.append([study_kind(kind).title]
                    + [_ms(results.sim3[s][kind].mrse) for s in TRACKED_SCENARIOS]
                    + [_ms(results.table5[kind][:, -1]), _ms(results.sim5[delays[-1]][kind].mrse),
                       format_number(float(np.median(np.where(np.isfinite(mrse), mrse,
                                                              np.inf))))])
    note = _gravity_note(results)
    return [
        "The paper compares T1 with IT2 only. A linear PD on the link angles, u = kp z1 + kd z2 "
        "(the fuzzy controllers' inputs and ±40 V limit), and the same PD plus the static "
        "gravity voltage of the reference, tuned by the same swarm with the same budget, show "
        "what the fuzzy machinery buys. " + (f"{note} " if note else "")
        + "They appear in every table above; side by side (MRSE, rad, mean ± std over seeds):",
        "",
        _table(header, rows),
    ]


def _robustness_section(results: StudyResults, figures, payload) -> list[str]:
    sample = results.monte_carlo
    robustness = results.settings.robustness
    mc = payload["robustness"]["monte_carlo"]
    rows = []
    for kind in kinds_in(results):
        pooled = mc["pooled"][kind]
        rows.append([study_kind(kind).title, _ms(sample.nominal[kind]),
                     format_number(pooled["p50"]),
                     f"{format_number(pooled['p5'])} – {format_number(pooled['p95'])}",
                     format_number(pooled["maximum"]), str(pooled["failed"]),
                     _ms(seed_medians(sample.mrse[kind]))])
    pair_rows = _pair_rows(mc["pairwise"])
    checks = [[study_kind(c.kind).title, str(c.draw), format_number(c.twin_mrse, 6),
               format_number(c.mujoco_mrse, 6), format_number(c.relative_gap, 2)]
              for c in results.crosschecks]
    largest = payload["robustness"]["largest_relative_gap"]
    by_kind = payload["robustness"]["largest_scenario_gap"]
    scenarios = list(dict.fromkeys(c.scenario for c in results.scenario_checks))
    scenario_rows = [[study_kind(kind).title] + [format_number(by_kind.get(kind, {}).get(name), 2)
                                                for name in scenarios]
                     for kind in kinds_in(results)]
    grid_rows = []
    difference = grid_difference(results.grid)
    if difference is not None:
        for i, amplitude in enumerate(robustness.amplitudes_v):
            grid_rows.append([f"{amplitude:g}"] + [
                format_number(difference["difference"][i, j], 3)
                + (" ↓" if difference["it2_significantly_lower"][i, j] else "")
                + (" ↑" if difference["it2_significantly_higher"][i, j] else "")
                for j in range(len(robustness.delays_s))])
    seeds = len(next(iter(results.tunings.values())))
    return [
        f"**Parameter error.** {len(sample.plants)} plants, each of the masses m, stiffnesses "
        f"K, motor resistances R and torque constants Km (Kb drawn with Km: one constant in "
        f"SI) scaled per joint by an independent uniform factor in "
        f"[{1 - robustness.spread:g}, {1 + robustness.spread:g}] (numpy Generator, seed "
        f"{robustness.seed}); the link inertias I stay the paper's. Every tuned seed "
        f"({seeds} per kind) runs the set point on the same plants; the PD gravity "
        "compensation keeps believing in the paper's plant. Pooled over seeds and plants, "
        "and per seed (the median over the plants, then mean ± std over seeds):",
        "",
        _table(["kind", "paper's plant", "median", "5th – 95th percentile", "worst", "failed",
                "per-seed median"], rows),
        "",
        "Per-seed medians, pairwise (is the first kind lower by more than the seed spread?):",
        "",
        _table(["comparison", "difference of means (rad)", "test", "beyond the spread"],
               pair_rows),
        "",
        _figure_md(figures, "monte-carlo"),
        "",
        "**Disturbance x delay.** Every tuned seed on the set point over the grid; the heat "
        "maps show the seed mean of the MRSE (rad), and IT2 − T1 (negative: IT2 better; ↓ "
        "IT2 significantly lower, ↑ significantly higher, Welch p < 0.05 over seeds). "
        "IT2 − T1 (rad), rows A (V), columns delay (s):",
        "",
        _table(["A \\ delay"] + [f"{d:g} s" for d in robustness.delays_s], grid_rows),
        "",
        _figure_md(figures, "grid"),
        "",
        f"**MuJoCo cross-check.** The first {robustness.mujoco_checks} Monte-Carlo plant(s) "
        "of every kind's best seed re-run per step on `MujocoPlant(params)` with "
        "`closed_loop.run`; largest relative MRSE gap to the twin: "
        f"**{format_number(largest, 2)}**.",
        "",
        _table(["kind", "draw", "twin MRSE (rad)", "MuJoCo MRSE (rad)", "relative gap"], checks),
        "",
        "**Every tuned seed on MuJoCo, scenario by scenario.** The numbers of Simulation 3 "
        "re-run per step on `MujocoPlant` (nominal plant); largest relative MRSE gap to the "
        "twin over the seeds. Chattering controllers amplify any difference of rounding "
        "between the two loops (and, under fixed-step RK4, the stiff friction ε = 1e-3 "
        "rad/s of links held still); gaps well above 1e-6 mark numbers that depend on "
        "rounding at that size.",
        "",
        _table(["kind"] + list(scenarios), scenario_rows),
    ]


def _procedure_line(procedure) -> str:
    """Say how one procedure tuned: objective, feed-forward, kinds, seeds and swarm."""
    kinds = ", ".join(study_kind(k).title for k in procedure.kinds())
    tuning = procedure.tuning
    if tuning is None:
        ran = ("no feed-forward" if procedure.feedforward == "none" else
               f"tuned without feed-forward, run with `{procedure.feedforward}`")
        return (f"- **{procedure.name}**: the shipped files `flexjoint_mj/data/tuned/paper/"
                f"<kind>.json` as one seed each ({kinds}): set-point MRSE alone, {ran}.")
    if tuning.objective == "paper":
        cost = "set-point MRSE alone (eq. 22)"
    else:
        objective = tuning.make_objective()
        cost = (f"set-point MRSE + {objective.variation_weight:g} rad/V x total variation of "
                "the voltages / (N + 1), worst over the nominal plant and a nudge K·(1 + 1e-7)")
        if tuning.draws:
            cost += (f", averaged with {tuning.draws} plant draws of ±"
                     f"{100 * tuning.plant_error:g} % on every constant but lengths and gear "
                     "ratios")
    return (f"- **{procedure.name}**: {cost}; feed-forward `{tuning.feedforward}`; {kinds}; "
            f"seeds 0-{tuning.seeds - 1}; {tuning.particles} particles x {tuning.iterations} "
            f"iterations = {tuning.evaluations} particle evaluations per tuning.")


def _procedure_rows(results: StudyResults) -> list[list[str]]:
    rows = []
    for name, procedure in results.procedures.items():
        for kind in procedure.kinds():
            effort = procedure_effort(procedure.setpoint[kind])
            rows.append([name, study_kind(kind).title,
                         _ms([t.cost for t in procedure.tunings[kind]]),
                         _ms(procedure.setpoint[kind].mrse),
                         _count(effort["reversals"]), _ms(effort["total_variation_v"], 3),
                         _ms(seed_medians(procedure.monte_carlo.mrse[kind])),
                         _ms(seed_medians(procedure.wide.mrse[kind]))])
    return rows


def _robust_lines(payload: Mapping[str, Any]) -> list[str]:
    rows = payload["procedures"]["robust_vs_nominal"]
    if not rows:
        return ["No procedure on plant draws in this run."]
    words = {"study": "m, K, R, Km", "wide": "every constant but geometry"}
    table = [[study_kind(r["kind"]).title, r["against"], words[r["sample"]],
              format_number(r["lower"]["mean"] if r["lower"]["failed"] == 0
                            else r["lower"]["median"]),
              format_number(r["higher"]["mean"] if r["higher"]["failed"] == 0
                            else r["higher"]["median"]),
              format_number(r["ratio"], 3), r["text"],
              "yes" if r["significant"] else ("sign right, no" if r["sign_right"] else "no")]
             for r in rows]
    lines = [_table(["kind", "against", "sample", "robust (rad)", "nominal (rad)",
                     "robust / nominal", "test", "robust lower beyond the spread"], table), ""]
    # The statements compare at equal search budget: the control has the same swarm and
    # seeds, only the draws differ; the other rows show what the larger swarm adds.
    held = [r for r in rows if r["against"] == "matched"]
    for row in held:
        kind = study_kind(row["kind"]).title
        verdict = ("holds" if row["significant"] else
                   "holds on average only, within the seed spread" if row["sign_right"]
                   else "does not hold")
        lines.append(f"- Tuning {kind} on plant draws lowers its per-seed median MRSE on the "
                     f"{words[row['sample']]} sample against the same swarm without draws: "
                     f"**{verdict}** (×{format_number(row['ratio'], 3)}; {row['text']}).")
    ratios = {(r["kind"], r["sample"]): r["ratio"] for r in held}
    for sample in ("study", "wide"):
        t1, it2 = ratios.get(("t1", sample)), ratios.get(("it2", sample))
        if t1 is not None and it2 is not None:
            lower = "IT2" if it2 < t1 else "T1"
            lines.append(f"- On the {words[sample]} sample, tuning on draws changes the "
                         f"median less unfavourably for {lower} (robust / same swarm without "
                         f"draws: T1 ×{format_number(t1, 3)}, IT2 ×{format_number(it2, 3)}; "
                         "beyond the seed spread only where a row above says so). The "
                         "footprint of uncertainty would show as a lower ratio for IT2 and, "
                         "under rule 12, as IT2 below T1 when both are tuned on draws.")
    return lines


def _procedures_section(results: StudyResults, figures, payload) -> list[str]:
    procedures = results.procedures
    if not procedures:
        return ["No second procedure in this run."]
    verdicts = payload["procedures"]["verdicts"]
    names = list(procedures)
    claims_by = {name: {c.key: c for c in p.claims} for name, p in procedures.items()}
    verdict_rows = []
    for key in verdicts:
        first = next(claims_by[n][key] for n in names if key in claims_by[n])
        verdict_rows.append([f"{first.claim} ({first.source})"]
                            + [f"**{verdicts[key][n]}**" if verdicts[key][n] else "—"
                               for n in names])
    why_rows = [[claims_by[n][key].claim, n, claims_by[n][key].ours, claims_by[n][key].reason]
                for key in verdicts for n in names if key in claims_by[n]]
    robustness = results.settings.robustness
    lines = [
        "The paper's procedure minimises the set-point MRSE alone. That lets the swarm pick "
        "chattering, near bang-bang loops, some of them chaotic (their MRSE moves with "
        "rounding): no one would deploy them, and a claim about which kind is better after "
        "tuning may then be a claim about which chattering loop was luckier. The second "
        "procedure tunes on the same set point with the deployable objective "
        "(`flexjoint_mj/objectives.py`) and reference feed-forward from the nominal model, "
        "and another also on plant draws (with its control: the same swarm without draws), "
        "so that the paper's set-point claims can be judged again with the same rules "
        "(`claims.py`, rules 1-3, 5, 11 and 12).",
        "",
    ]
    override = results.settings.feedforward_override
    if override is not None:
        lines += [f"> **Feed-forward override.** This run gave `--feedforward {override}`: "
                  f"every procedure below has feed-forward `{override}` in place of its own "
                  "(the lines below say each one's); the text above describes the "
                  "procedures as they are without the flag.", ""]
    lines += [_procedure_line(p) for p in procedures.values()] + [
        "",
        "Gravity-compensated PD is not tuned by the second procedures: on a set point the "
        "flatness feed-forward of the constant reference is exactly the static gravity "
        "voltage, so PD with feed-forward already is that law (the two differ only in where "
        "the ±40 V limit acts while the feedback saturates). The procedure on "
        "plant draws tunes T1 and IT2, the kinds whose robustness the paper credits to the "
        "footprint of uncertainty. Every procedure uses the same seeds 0, 1, ..., so its "
        "tunings start from the same swarms as the others'.",
    ]
    if results.settings.quick:
        lines += ["", "> **Quick run.** The second procedures were tuned here with one seed "
                  "each at a tiny swarm (stated above), a check that their pipeline runs; "
                  "their numbers say nothing about the procedures. A full run tunes them at "
                  "the paper's swarm."]
    lines += [
        "",
        "**The claims under each procedure** (the same rules, the same set-ups; the paper "
        "procedure's verdicts of rules 1-3, 5 and 11 are those of the summary):",
        "",
        _table(["claim (where)"] + names, verdict_rows),
        "",
        _table(["claim", "procedure", "ours", "why"], why_rows),
        "",
        "**Accuracy and effort per procedure** (mean ± std over seeds; effort of the larger "
        "motor on the nominal set point: reversals outside a 0.5 V dead band, total "
        "variation of the applied voltage; Monte-Carlo: the per-seed median MRSE over "
        f"{robustness.draws} plants of each sample, feed-forward from the nominal model):",
        "",
        _table(["procedure", "kind", "tuning cost (rad)", "set-point MRSE (rad)",
                "reversals", "total variation (V)", "median under m, K, R, Km error (rad)",
                "median under every-constant error (rad)"], _procedure_rows(results)),
        "",
        _figure_md(figures, "procedures-setpoint"),
        "",
        _figure_md(figures, "procedures-voltages"),
        "",
        _figure_md(figures, "procedures-table5"),
        "",
        "**Tuned on plant draws against tuned on the nominal plant.** The paper credits "
        "IT2's footprint of uncertainty with robustness; the fair test tunes both kinds for "
        "robustness and runs them on plants none was tuned on: the study's sample (m, K, R "
        f"and Km ±{100 * robustness.spread:g} %, seed {robustness.seed}) and a second one "
        "with every constant but the lengths and gear ratios in error (seed "
        f"{payload['procedures']['wide_sample']['seed']}); the tuning's own draws use "
        "another seed. Per-seed medians, seed comparison:",
        "",
    ] + _robust_lines(payload) + [
        "",
        _figure_md(figures, "procedures-monte-carlo"),
        "",
        "A larger run would add: more draws in the tuning cost (a handful of draws of a "
        "twenty-constant error is a coarse sample, and the swarm can fit it), more seeds "
        "(with three seeds per kind only large differences pass the t-test) and the paper's "
        "swarm for the procedure on draws (on draws the swarm's exact caps almost never "
        "bind, so each of its particle evaluations costs the full runs on every plant, and "
        "the time budget of one machine limits it to a small swarm). Seeds are independent, "
        "so on more machines the tunings run side by side and the time of the study is "
        "close to that of its longest tuning.",
    ]
    return lines


def _measurement_cell(medians: Mapping[str, np.ndarray], level: int) -> str:
    """Format one kind at one level: MRSE, total variation and reversals (medians)."""
    return (f"{format_number(medians['mrse'][level])} · "
            f"{format_number(medians['total_variation_v'][level], 3)} V · "
            f"{format_number(medians['reversals'][level], 3)}")


def _sensor_words(sensors) -> str:
    """Say what one sensor set measures: counts, speed estimate, noise."""
    def counts(value, what):
        return f"exact {what} angles" if value is None else f"{what} encoders of {value} counts"

    speed = ("the exact link speed" if sensors.speed_cutoff_hz is None else
             f"the link speed by a first-order filtered difference at "
             f"{sensors.speed_cutoff_hz:g} Hz")
    noise = ("no noise" if not sensors.noisy else
             f"noise of {sensors.link_noise_rad:g} rad (links), {sensors.motor_noise_rad:g} rad "
             "(rotors)")
    return (f"{counts(sensors.link_counts_per_rev, 'link')} per turn, "
            f"{counts(sensors.motor_counts_per_rev, 'motor')} per rotor turn, {speed}, {noise}")


def _measurement_section(results: StudyResults, figures) -> list[str]:
    if not results.measurement:
        return ["No measurement levels in this run."]
    measurement = results.settings.measurement
    first = next(iter(results.measurement.values())).runs
    base = first.sensors[1]
    noise = ", ".join(f"{s:g}" for s in measurement.noise_rad)
    seconds = results.timings.get("measurement")
    lines = [
        "The paper's controllers see the exact state. A real arm reads quantised encoder "
        "counts, estimates the speed by a filtered difference (with its lag) and sees noise; "
        "the paper credits IT2's footprint of uncertainty with handling uncertainty, so the "
        "test here is whether IT2 loses less accuracy than T1 as the measurement worsens "
        "(rule 13 of `claims.py`). Every tuned seed of every kind of the paper's procedure "
        "and of the deployable one (both tune on the set point with ideal sensors) runs the "
        "1 rad set point at each level (`flexjoint_mj/sensors.py`):",
        "",
        "- **ideal**: the exact angles and speeds (the tuning's measurement);",
        f"- **{base.name}** (the study's `--sensors`, the `realistic` preset when they are "
        f"ideal): {_sensor_words(base)};",
        f"- **{base.name} + σ**: the same with white normal noise on the link angles of σ = "
        f"{noise} rad in place of its own, and on the rotor angles of σ / r rotor radians "
        "(the same angle seen at the link through the gear), before the quantisation.",
        "",
        f"Each noisy level runs {measurement.noise_seeds} noise realisation(s) (seeds "
        f"{', '.join(str(s) for s in first.noise_seeds)}); realisation j is the same "
        "standard-normal sequence at every level and for every kind and seed, so the kinds "
        "are compared on the same noise and the levels differ in its size alone. A seed's "
        "value at a level is its mean over the realisations, so that no verdict rests on "
        "one noise draw; rule 13 compares, per seed, the growth MRSE(level) - MRSE(ideal) of "
        "IT2 and T1 over the seed spread (`compare`), the baselines stated beside them. "
        "Cells: median over seeds of the set-point MRSE (rad) · the larger motor's total "
        "variation of the applied voltage (V) · its polarity reversals outside a 0.5 V dead "
        "band (noise fed into a high-gain loop shows up first as chattering).",
    ]
    if results.settings.quick:
        lines += ["", "> **Quick run.** Fewer levels and one realisation, on the shipped "
                  "tunings and the tiny deployable swarm: one seed per kind, so no verdict "
                  "can be more than *partly*; a check of the pipeline, not a result."]
    for name, item in results.measurement.items():
        runs = item.runs
        kinds = runs.kinds()
        medians = {k: measurement_medians(runs, k) for k in kinds}
        rows = [[label] + [_measurement_cell(medians[k], i) for k in kinds]
                for i, label in enumerate(runs.labels)]
        lines += ["", f"**{name}** ({item.title}; {len(next(iter(runs.mrse.values())))} "
                  "seed(s) per kind):", "",
                  _table(["level"] + [study_kind(k).title for k in kinds], rows)]
    claims = [(name, item.claim) for name, item in results.measurement.items()
              if item.claim is not None]
    if claims:
        lines += ["", "**Rule 13 under each procedure:**", "",
                  _table(["procedure", "verdict", "ours", "why"],
                         [[name, f"**{c.verdict}**", c.ours, c.reason] for name, c in claims])]
    lines += ["", _figure_md(figures, "measurement"), ""]
    if seconds is not None:
        count = sum(item.runs.run_count() for item in results.measurement.values())
        lines.append(f"The stage ran {count} set-point runs of the twin in {seconds:.1f} s.")
    return lines


def _cannot_compare_section() -> list[str]:
    return [
        "- **Absolute MRSE of Table 5.** The paper's set-point value is lost (we use 1 rad), "
        "its membership functions survive only as lost figures, and its printed gains do "
        "not work on the plant as specified (docs/paper-corrections.md). Our MRSE "
        "therefore differs in scale; "
        "the claims judged are who wins, by how much relative to the seed spread, and how "
        "the gap changes with A.",
        "- **Tracking errors (Simulations 2 and 3).** Fig. 7's trajectory is lost; ours is a "
        "stand-in with similar speeds, so the paper's 0.02 rad and 6-8e-3 rad are indicative "
        "only. The rules still compare sizes (within a factor 2), and say so when ours differ.",
        "- **Table 4's scaling factors.** Ours come from a search over 1e-3 to 1e3 with the "
        "membership functions tuned too, on a plant where Table 3/4 read literally barely "
        "move the arm; the values are shown, not judged.",
        "- **Figs. 8-18.** Our figures are counterparts computed on our scenarios, not "
        "copies; shapes (overshoot, oscillation, chattering) are judged through the metrics.",
    ]


def _videos_section(videos, planned: Sequence[str]) -> list[str]:
    if not videos:
        return ["Not rendered in this run (`--quick` or `--no-videos`); a full run films the "
                "best T1 beside the best IT2: " + "; ".join(planned) + "."]
    return [f"- [{video['caption']}]({video['file']})" for video in videos]


def _rederive_section(results: StudyResults) -> list[str]:
    amplitudes = list(results.settings.table5_amplitudes_v)
    amplitude = amplitudes[min(2, len(amplitudes) - 1)]
    value = results.table5["it2"][results.best_index("it2"), amplitudes.index(amplitude)]
    override = results.settings.feedforward_override
    # simulate --feedforward overrides the file's own, as the study's flag did.
    flag = "" if override is None else f" --feedforward {override}"
    return [
        "Every number comes from the twin with the controller's own settings, so the per-step "
        "analytic loop re-derives it (they agree to about 1e-9 relative). For example the "
        f"Table 5 cell A = {amplitude:g} V of the best IT2 seed ({results.best['it2'].seed}), "
        f"{format_number(value, 10)} rad:",
        "",
        "```",
        "python -m flexjoint_mj.simulate --params flexjoint_mj/data/tuned/paper/it2.json "
        f"--scenario setpoint --disturbance {amplitude:g} --plant analytic{flag} "
        "--json it2.json",
        "```",
        "",
        "`results.json` holds every number of this report (per seed, per draw); the full "
        "run's tunings are cached in `tunings/` of the output folder (not committed).",
    ] + _rederive_procedure(results)


def _rederive_procedure(results: StudyResults) -> list[str]:
    """Say how to re-derive one number of the deployable procedure, if it ran."""
    procedure = results.procedures.get("deployable")
    if procedure is None or "it2" not in procedure.tunings:
        return []
    amplitudes = list(results.settings.table5_amplitudes_v)
    amplitude = amplitudes[min(2, len(amplitudes) - 1)]
    best = procedure.best["it2"]
    value = procedure.table5["it2"][procedure.best_index("it2"), amplitudes.index(amplitude)]
    # The parameter file carries its feed-forward, so simulate applies it as the twin did.
    path = best.path.relative_to(best.path.parents[2 if results.settings.quick else 1])
    return [
        "",
        f"The deployable procedure's numbers come the same way; the Table 5 cell A = "
        f"{amplitude:g} V of its best IT2 seed ({best.seed}), with "
        f"{'no' if procedure.feedforward == 'none' else procedure.feedforward} feed-forward, "
        f"{format_number(value, 10)} rad, from the output folder:",
        "",
        "```",
        f"python -m flexjoint_mj.simulate --params tunings/{path.as_posix()} --scenario "
        f"setpoint --disturbance {amplitude:g} --plant analytic --json it2-deployable.json",
        "```",
    ]


def report_markdown(results: StudyResults, payload: Mapping[str, Any],
                    planned_videos: Sequence[str]) -> str:
    """Return the text of ``report.md``.

    Parameters
    ----------
    results : StudyResults
        The study.
    payload : mapping
        Its ``results.json`` content (:func:`~.analysis.results_dict`), with the
        figures and videos written; the report shows the same numbers.
    planned_videos : sequence of str
        What each video of a full run shows, said when this run filmed none.

    Returns
    -------
    str
        The Markdown, one ``##`` heading per entry of :data:`SECTIONS`.
    """
    quick = results.settings.quick
    figures, videos = payload["figures"], payload["videos"]
    parts = ["# Reproduction of *Type-2 Fuzzy Control for a Flexible-joint Robot Using "
             "Voltage Control Strategy*", ""]
    if quick:
        parts += ["> **Quick run.** No tuning: the shipped tuned files stand in as a single "
                  "seed per kind, so seed statistics are unavailable and no seed-based claim "
                  "can be more than *partly* reproduced; the robustness study is small "
                  f"({len(results.monte_carlo.plants)} draws). The full run "
                  "(`python -m flexjoint_mj.reproduce`) redoes the tuning.", ""]
    bodies = (
        _summary_section(results, payload),
        _setup_section(results, payload["meta"]),
        _sim1_section(results, figures),
        _sim2_section(results, figures),
        _sim3_section(results, figures),
        _fair_section(results, payload),
        _table5_section(results, figures),
        _sim5_section(results, figures),
        _baselines_section(results),
        _robustness_section(results, figures, payload),
        _procedures_section(results, figures, payload),
        _measurement_section(results, figures),
        _cannot_compare_section(),
        _videos_section(videos, planned_videos),
        _rederive_section(results),
    )
    for heading, body in zip(SECTIONS, bodies, strict=True):
        parts += [f"## {heading}", ""] + list(body) + [""]
    return "\n".join(parts)
