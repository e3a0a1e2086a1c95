"""Make the shipped deployable tunings: every kind on every scenario, best of several seeds.

Each (scenario, kind, seed) is one ``python -m flexjoint_mj.tune`` run of the scenario's
recipe below at the paper's swarm (150 particles x 100 iterations), kept in ``--work``
with its checkpoint, so an interrupted run resumes and a finished one is reused. One
seed becomes ``flexjoint_mj/data/tuned/deployable/<scenario>/<kind>.json``: the tuned
parameter file itself (its ``meta`` is ``tune``'s provenance), with ``meta.shipped``
added: the recipe, every seed's best cost, the scores below and which seed won.

Which seed: every seed's tuned controller is scored by its own tuning's objective
(``feedforward_costs``: the file's cost recomputed) and by that objective with four
±20 % plant draws added, their mean (:data:`SELECTION_DRAWS`; ``selection_costs``,
``selection_objective``), and the lowest selection cost ships: of controllers about
equally good on the nominal plant, the one that keeps its accuracy under parameter
error. The draws are the objective's own (its ``draw_seed``), not the acceptance
figures'. By the nominal cost alone the set point's T1 (seed 0) would lose 2.5 times
its cost to the draws where seed 2 loses 1.15 times, and the tracking IT2 (seed 2)
0.38 rad to 20 % less winding resistance on joint 1. On ``tracking``
(:data:`BUDGETED`) only candidates whose voltages keep a deployable tracking
controller's budget on the nominal plant, ideal and through the realistic sensors,
are chosen from (``within_budget``: reversals, total variation, no saturation after
the start; accuracy is not looked at): the draws favour stiffer gains, whose encoder
noise the objective's variation term prices but does not cap (the tracking PD of seed
4 spends 524 V through the sensors, against a budget of 400).

    python scripts/ship_tunings.py --work /tmp/ship [--scenarios tracking,sine] [--seeds 3]
    python scripts/ship_tunings.py --work /tmp/ship --scenarios setpoint --from-study DIR

``--from-study DIR`` takes the set-point seeds from a full reproduction's tunings
cache (``DIR/tunings/deployable/<kind>-seed<N>.json``) instead: the study's deployable
procedure tunes with exactly the set-point recipe, so those are the same tunings.

The recipes (docs/deployable-control.md says why):

* ``setpoint``: the deployable objective (MRSE plus weighted voltage variation, worst
  of the nominal plant and a physically identical nudge) with flatness feed-forward,
  as the reproduction's deployable procedure tunes;
* ``tracking``: the same on the tracking reference, through the realistic sensors (so
  that the voltages stay smooth on what a real controller reads);
* ``sine``: the deployable objective on the sine scenario.

One kind departs from its scenario's recipe (:data:`KIND_RECIPES`): the tracking PD
is tuned with the voltage variation weighted 2.25e-2 rad/V instead of 2e-2. A PD
passes the encoders' quantisation to the voltage at its fixed derivative gain, and
at 2e-2 the swarm (three seeds) settles on gains that spend 445 V per 10 s on motor
1 through the realistic sensors, past the 400 V a deployable controller may. Of the
weights tried on seed 0 (2.25e-2, 2.5e-2, 3e-2, 4e-2) 2.25e-2 is the smallest that
keeps it inside; the best of three seeds there spends 216 V, at a tracking MRSE of
2.5e-3 rad against 2.0e-3. The fuzzy controllers, whose gain falls near zero error,
stay inside at 2e-2.

The tracking gains are scored so with the flatness feed-forward they were tuned with,
with the planned start from rest (``flatness+start``) and with that feed-forward
corrected online by the motors' identified voltage equations
(``flatness+start+adaptive``, :mod:`flexjoint_mj.adaptation`;
:data:`DEPLOYED_FEEDFORWARDS`), and the lowest over seeds and feed-forwards ships.
The identification leaves the nominal plant's figures about where they are and takes
most of a back-EMF error away, which the draws' selection cost sees: without integral
action it lowers every seed's selection cost, of every kind. Where it makes a
candidate miss the voltage budget or the accuracy below (the IT2 of seed 1 with
integral gains (100, 300), which answers the hundredths of a volt of a nominal run's
correction by ringing), that candidate is not chosen.
The swarm does not tune with the planned start itself: on the nominal plant the
planned feed-forward alone tracks to 7e-4 rad, so the swarm turns the feedback off
(every kind, 40 x 30 swarms: ±20 % draws median 0.04-0.2 rad, unseen references
2.5-3.5e-2), while the unplanned start from rest is a 3-5e-2 rad disturbance the
gains have to reject.

On ``tracking`` each candidate (seed and feed-forward) is also scored with integral
action on the error added (:data:`INTEGRAL_GAINS`, every pair of joint gains from the
list, :mod:`flexjoint_mj.integral`): the feed-forward comes from the nominal model, so
an error in the winding resistance, the torque constant or a mass leaves a steady
offset that feedback on the error and its rate alone only shrinks. The swarm does not
tune the integral gains; each candidate is scored with each pair by the same
selection cost, within the same voltage budget and keeping a deployable tracking
controller's accuracy on the nominal plant (``accurate``: MRSE, the largest error after
the start and from the holding start over the whole run,
:data:`flexjoint_mj.acceptance.TRACKING_TARGETS`, on the twin; the
draws' figure of the acceptance is not looked at), and the lowest ships (``integral``
in ``meta.shipped``: the pairs, their selection costs and verdicts, seed by seed). The
accuracy test is there because the draws' mean pays for robustness with nominal
accuracy: without it the T1 and PD picked gains of 100 and 300 V/(rad·s) whose largest
error after the start is 9.1e-3 and 5.2e-3 rad.
With the planned start there is no start-up sag for an integral to wind up on.

A seed's tuning is reused only if it was made by the same flags (kept beside it as
``<kind>-seed<N>.command.json``); otherwise its files are removed and it runs again.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import shlex
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
TUNED = ROOT / "flexjoint_mj" / "data" / "tuned" / "deployable"
KINDS = ("t1", "it2", "pd")
RECIPES = {
    "setpoint": ["--scenario", "setpoint"],
    "tracking": ["--scenario", "tracking", "--sensors", "realistic"],
    "sine": ["--scenario", "sine"],
}
KIND_RECIPES = {("tracking", "pd"): ["--variation-weight", "0.0225"]}
"""Flags added to a scenario's recipe for one kind (see the module docstring)."""
DEPLOYED_FEEDFORWARDS = {"tracking": ("flatness", "flatness+start", "flatness+start+adaptive")}
"""Per scenario, the feed-forwards each seed's gains are scored with when shipped (default:
the one they were tuned with); the lowest cost over seeds and these ships."""
SELECTION_DRAWS = 4
"""Plant draws (±20 %, their mean, as ``tune --plants 4 --robust mean``) added to each
tuning's objective to choose which seed (and feed-forward) ships."""
INTEGRAL_GAINS = {"tracking": (0.0, 10.0, 30.0, 100.0, 300.0)}
"""Per scenario, the integral gains (V/(rad·s)) of which every pair (joint 1, joint 2) is
scored with each candidate when shipped (default: none)."""
BUDGETED = ("tracking",)
"""Scenarios whose candidates must keep the voltage budget of a deployable tracking
controller (:func:`_within_budget`) to be chosen."""


def recipe(scenario: str, kind: str) -> list[str]:
    """The ``tune`` flags of one scenario and kind, seed apart."""
    return ["--controller", kind, *RECIPES[scenario], *KIND_RECIPES.get((scenario, kind), [])]


def _tune(scenario: str, kind: str, seed: int, work: pathlib.Path) -> dict:
    """One seed's tuning (run unless its report exists); return its report."""
    stem = work / scenario / f"{kind}-seed{seed}"
    report = stem.with_suffix(".report.json")
    flags = [*recipe(scenario, kind), "--seed", str(seed)]
    made_by = stem.with_suffix(".command.json")
    outputs = [report, stem.with_suffix(".json"), stem.with_suffix(".pso.npz")]
    if not made_by.exists() or json.loads(made_by.read_text(encoding="utf-8")) != flags:
        for path in outputs:  # another (or an unknown) recipe's: not to reuse or resume
            path.unlink(missing_ok=True)
    if not report.exists():
        stem.parent.mkdir(parents=True, exist_ok=True)
        made_by.write_text(json.dumps(flags) + "\n", encoding="utf-8")
        command = [sys.executable, "-m", "flexjoint_mj.tune", *flags,
                   "--out", str(outputs[1]), "--json", str(report),
                   "--checkpoint", str(outputs[2])]
        print("$", shlex.join(command[1:]), flush=True)
        subprocess.run(command, check=True)
    return json.loads(report.read_text(encoding="utf-8"))


def _rescored(tuned: list[dict], objectives: list[dict], modes: tuple[str, ...],
              draws: int = 0, integrals: tuple = ((0.0, 0.0),)
              ) -> tuple[dict[str, list], dict]:
    """Each seed's cost, with each feed-forward of ``modes``, under its tuning's objective
    (``objectives``, as recorded) with ``draws`` plant draws added (their mean); and that
    objective's record. With several ``integrals`` (pairs of integral gains) each seed's
    entry is the list of its costs with each pair, else its cost without integral."""
    from flexjoint_mj.kinds.files import controller_from_dict, with_feedforward, with_integral
    from flexjoint_mj.objectives import Objective
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.sensors import SensorSettings
    from flexjoint_mj.tuning import objective_terms

    costs: dict[str, list[float]] = {mode: [] for mode in modes}
    for data, spec in zip(tuned, objectives, strict=True):
        settings = data["meta"]["settings"]
        goal = Objective(spec["name"], variation_weight=spec["variation_weight"],
                         nudges=tuple(spec["nudges"]), draws=spec["draws"] + draws,
                         plant_error=spec["plant_error"],
                         draw_fields=tuple(spec["draw_fields"]), draw_seed=spec["draw_seed"],
                         reversal_band_v=spec["reversal_band_v"],
                         robust="mean" if draws else spec["robust"],
                         scenario_weights=spec["scenario_weights"])
        sensors = (SensorSettings.from_dict(settings["sensors"]) if "sensors" in settings
                   else None)
        scenario = get_scenario(settings["scenario"])
        controller = controller_from_dict(data)
        for mode in modes:
            values = [objective_terms(with_integral(with_feedforward(controller, mode), gains),
                                      scenario, objective=goal, sensors=sensors)["cost"]
                      for gains in integrals]
            costs[mode].append(values if len(integrals) > 1 else values[0])
    return costs, goal.to_dict()


def _nominal_figures(data: dict, mode: str, gains: tuple = (0.0, 0.0)) -> dict[str, dict]:
    """A candidate's loop figures on the nominal plant (twin), as the verdicts read them.

    ``ideal`` and ``sensed`` (through the realistic sensors) from the scenario's start,
    ``holding`` from the holding start (ideal).
    """
    from flexjoint_mj.acceptance import REVERSAL_BAND_V, loop_figures
    from flexjoint_mj.kinds.files import controller_from_dict, with_feedforward, with_integral
    from flexjoint_mj.params import PAPER_PLANT
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.sensors import REALISTIC
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    controller = with_integral(with_feedforward(controller_from_dict(data), mode), gains)
    scenario = get_scenario(data["meta"]["settings"]["scenario"])
    batch = ControllerBatch.from_controllers([controller])
    cases = {"ideal": (scenario, None), "sensed": (scenario, REALISTIC),
             "holding": (dataclasses.replace(scenario, start="holding"), None)}
    return {name: loop_figures(simulate_batch(batch, case, record=True, sensors=sensors,
                                              reversal_band_v=REVERSAL_BAND_V,
                                              feedforward_model=PAPER_PLANT), 0)
            for name, (case, sensors) in cases.items()}


def _within_budget(figures: dict[str, dict]) -> bool:
    """Whether a candidate keeps the voltage budget on the nominal plant (twin).

    The limits a deployable tracking controller's voltages must keep, ideal and through
    the realistic sensors (:data:`flexjoint_mj.acceptance.TRACKING_TARGETS`,
    :data:`~flexjoint_mj.acceptance.SENSOR_TARGETS`): reversals, total variation, no
    saturation after the start. Accuracy is not looked at. ``figures`` are
    :func:`_nominal_figures`'.
    """
    from flexjoint_mj.acceptance import SENSOR_TARGETS, TRACKING_TARGETS

    ideal, sensed = figures["ideal"], figures["sensed"]
    return (max(ideal["reversals_per_motor"]) <= TRACKING_TARGETS["reversals_per_motor"]
            and max(ideal["total_variation_v_per_motor"])
            <= TRACKING_TARGETS["total_variation_v_per_motor"]
            and ideal["saturated_periods_after_settle"] == 0
            and max(sensed["reversals_per_motor"]) <= SENSOR_TARGETS["reversals_per_motor"]
            and max(sensed["total_variation_v_per_motor"])
            <= SENSOR_TARGETS["total_variation_v_per_motor"])


def _accurate(figures: dict[str, dict]) -> bool:
    """Whether a candidate keeps a deployable tracking controller's accuracy on the nominal
    plant (twin, ideal sensors): its MRSE, its largest error after the start, and from the
    holding start over the whole run (:data:`flexjoint_mj.acceptance.TRACKING_TARGETS`).
    ``figures`` are :func:`_nominal_figures`'."""
    from flexjoint_mj.acceptance import TRACKING_TARGETS

    ideal, bound = figures["ideal"], TRACKING_TARGETS["max_error_after_settle_rad"]
    return (ideal["mrse_rad"] <= TRACKING_TARGETS["mrse_rad"]
            and ideal["max_error_after_settle_rad"] <= bound
            and figures["holding"]["max_error_rad"] <= bound)


def _with_integral(files: list[dict], objectives: list[dict], modes: tuple[str, ...],
                   values: tuple[float, ...], candidates: list[tuple[int, str]]
                   ) -> tuple[dict, int, str, tuple[float, float]]:
    """Score every candidate (seed, feed-forward) with every pair of integral gains.

    Returns the record for ``meta.shipped.integral`` and the winner: seed, feed-forward
    and gains, the lowest selection cost among the pairs within the voltage budget and
    the nominal accuracy (all pairs when none is).
    """
    pairs = [(a, b) for a in values for b in values]
    selection, _ = _rescored(files, objectives, modes, SELECTION_DRAWS, tuple(pairs))
    seeds = range(len(files))
    figures = {m: [[_nominal_figures(files[s], m, pair) for pair in pairs] for s in seeds]
               for m in modes}
    budget = {m: [[_within_budget(f) for f in row] for row in figures[m]] for m in modes}
    accurate = {m: [[_accurate(f) for f in row] for row in figures[m]] for m in modes}
    options = [(s, m, i) for s, m in candidates for i in range(len(pairs))]
    kept = [(s, m, i) for s, m, i in options
            if budget[m][s][i] and accurate[m][s][i]] or options
    seed, mode, index = min(kept, key=lambda c: selection[c[1]][c[0]][c[2]])
    record = {"gains_tried": [list(pair) for pair in pairs], "selection_costs": selection,
              "within_budget": budget, "accurate": accurate,
              "chosen_gain": list(pairs[index])}
    return record, seed, mode, pairs[index]


def _from_study(kind: str, folder: pathlib.Path) -> tuple[list[float], list[dict]]:
    """Every cached seed of the study's deployable procedure for ``kind``, in seed order."""
    files = sorted(folder.glob(f"{kind}-seed*.json"),
                   key=lambda path: int(path.stem.rsplit("seed", 1)[1]))
    if not files:
        raise SystemExit(f"no {kind}-seed*.json in {folder}")
    tuned = [json.loads(path.read_text(encoding="utf-8")) for path in files]
    return [t["meta"]["best_cost"] for t in tuned], tuned


def main() -> int:
    from flexjoint_mj.kinds.files import feedforward_keys

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=pathlib.Path, required=True,
                        help="folder for the seeds' tunings, reports and checkpoints")
    parser.add_argument("--scenarios", default=",".join(RECIPES),
                        help="comma-separated scenarios (default all)")
    parser.add_argument("--kinds", default=",".join(KINDS), help="comma-separated kinds")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per kind (default 3)")
    parser.add_argument("--from-study", type=pathlib.Path, default=None,
                        help="set point only: a full reproduction's output folder")
    args = parser.parse_args()
    for scenario in args.scenarios.split(","):
        if args.from_study is not None and scenario != "setpoint":
            raise SystemExit("--from-study gives the set point's tunings only")
        for kind in args.kinds.split(","):
            if args.from_study is None:
                reports = [_tune(scenario, kind, seed, args.work)
                           for seed in range(args.seeds)]
                costs = [r["best_cost"] for r in reports]
                objectives = [r["objective"] for r in reports]
                files = [json.loads((args.work / scenario / f"{kind}-seed{seed}.json")
                                    .read_text(encoding="utf-8"))
                         for seed in range(args.seeds)]
                command = ["python", "-m", "flexjoint_mj.tune", *recipe(scenario, kind),
                           "--seed", "N"]
            else:
                costs, files = _from_study(kind, args.from_study / "tunings" / "deployable")
                objectives = [f["meta"]["settings"]["objective"] for f in files]
                command = ["python", "-m", "flexjoint_mj.reproduce", "(deployable procedure)"]
            modes = DEPLOYED_FEEDFORWARDS.get(scenario,
                                              (files[0]["meta"]["settings"]["feedforward"],))
            scored, _ = _rescored(files, objectives, modes)
            selection, goal = _rescored(files, objectives, modes, SELECTION_DRAWS)
            candidates = [(s, m) for m in modes for s in range(len(costs))]
            budget = None
            if scenario in BUDGETED:
                budget = {m: [_within_budget(_nominal_figures(files[s], m))
                              for s in range(len(costs))] for m in modes}
                kept = [(s, m) for s, m in candidates if budget[m][s]]
                candidates = kept or candidates  # none keeps it: the best of all, flagged
            best, mode = min(candidates, key=lambda pair: selection[pair[1]][pair[0]])
            gains, integral = (0.0, 0.0), None
            if scenario in INTEGRAL_GAINS:
                integral, best, mode, gains = _with_integral(
                    files, objectives, modes, INTEGRAL_GAINS[scenario],
                    [(s, m) for m in modes for s in range(len(costs))])
            tuned = files[best]
            for key in ("feedforward", "feedforward_start", "integral_gain"):
                tuned.pop(key, None)
            tuned.update(feedforward_keys(mode))
            if any(gains):
                tuned["integral_gain"] = list(gains)
            tuned["meta"]["shipped"] = {
                "recipe": command, "seeds": list(range(len(costs))), "best_costs": costs,
                "feedforward_costs": scored, "selection_objective": goal,
                "selection_costs": selection, "within_budget": budget, "feedforward": mode,
                "chosen_seed": best, "made_by": "python scripts/ship_tunings.py"}
            if integral is not None:
                tuned["meta"]["shipped"]["integral"] = integral
            target = TUNED / scenario / f"{kind}.json"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(json.dumps(tuned, indent=1) + "\n", encoding="utf-8")
            print(f"{scenario} {kind}: seed {best} of {costs} -> {target.relative_to(ROOT)}",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
