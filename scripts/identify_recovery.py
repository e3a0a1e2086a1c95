"""How well identify recovers plants it never saw: the recovery and validation targets.

    python scripts/identify_recovery.py [--plants 20] [--rotor-mount base|link]
        [--duration 30] [--seed 2027] [--out FILE.json] [--checkpoint FILE.jsonl]

Draws ``--plants`` plants with every constant but the geometry within ±20 %
(:func:`flexjoint_mj.uncertainty.draw_plants`, ``ALL_BUT_GEOMETRY``); for each, records
the designed excitation (``identify --design``'s experiment at ``--duration``) under
the shipped tracking PD on MuJoCo through the realistic sensors (the controller's model
the paper's plant, as on a real arm), then identifies the default constants from the
run with the motor's datasheet values (R, L, Km = Kb) given, and reports

- each constant's relative error (median and worst over plants and constants);
- how often the 95 % intervals cover the truth;
- validation: the tracking scenario recorded on the same plant (held out), its
  voltages replayed on the identified and on the true plant, the link angles' RMS
  difference;
- the wall time of each identification.

With ``--checkpoint FILE.jsonl`` each plant's figures are appended to FILE as soon as
they are measured, and a run started with an existing FILE skips the plants it holds
(of the same settings), so a study stopped part way goes on where it stopped.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

from flexjoint_mj.closed_loop import run as closed_loop_run
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.identification.design import DesignSettings, design_experiment
from flexjoint_mj.identification.fit import identify
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import DEFAULT_CANDIDATES, Terms, terms_of
from flexjoint_mj.identification.rollout import (
    RecordedVoltage,
    recorded_scenario,
    rollout_batch,
)
from flexjoint_mj.identification.runs import check_run
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import MujocoPlant
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants


def record(truth, scenario, rotor_mount: str, name: str):
    """The scenario under the shipped tracking PD on MuJoCo, as a checked run."""
    controller = shipped_controller("pd", "tracking")
    plant = MujocoPlant(truth, rotor_mount=rotor_mount)
    trajectory = closed_loop_run(plant, controller, scenario, feedforward_model=PAPER_PLANT,
                                 sensors=REALISTIC)
    return check_run(name, {"time_s": trajectory.time_s, "voltage": trajectory.voltage,
                            **trajectory.run_channels()})


def replay(plant, run, rotor_mount: str):
    """The run's voltages replayed on ``plant`` from the run's true first state."""
    scenario = recorded_scenario(run.name, run.duration_s, run.period_s, run.q_measured[0],
                                 run.qm_measured[0], run.current[0])
    where = "mujoco" if rotor_mount == "link" else "twin"
    return rollout_batch([plant], scenario, RecordedVoltage(run.time_s, run.voltage),
                         plant=where, rotor_mount=rotor_mount)[0]


def _settings(args) -> dict:
    return {"plants": args.plants, "rotor_mount": args.rotor_mount,
            "duration_s": args.duration, "seed": args.seed, "no_current": args.no_current}


def _done(path, settings: dict) -> dict:
    """The plants a checkpoint already holds for these settings, by index."""
    if path is None or not path.exists():
        return {}
    rows = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        row = json.loads(line)
        if row.get("settings") != settings:
            raise SystemExit(f"{path}: a checkpoint of other settings ({row.get('settings')}); "
                             "give another --checkpoint")
        rows[row["plant"]] = row
    return rows


def study_plant(index: int, truth, design, held_out, args) -> dict:
    """Record, identify and validate one plant; return its figures."""
    run = record(truth, design.scenario, args.rotor_mount, f"excitation-{index}")
    if args.no_current:
        run = check_run(run.name, {"time_s": run.time_s, "voltage": run.voltage,
                                   "q_measured": run.q_measured,
                                   "qm_measured": run.qm_measured})
    datasheet = PAPER_PLANT.replace(R=truth.R, L=truth.L, Km=truth.Km, Kb=truth.Kb)
    started = time.perf_counter()
    result = identify([run], Terms(terms_of(DEFAULT_CANDIDATES), datasheet),
                      MeasurementModel.from_sensors(REALISTIC),
                      plant="mujoco" if args.rotor_mount == "link" else "twin",
                      rotor_mount=args.rotor_mount, drop_unidentifiable=True)
    wall = time.perf_counter() - started
    values = result.terms.values(truth)
    error = result.estimates / values - 1.0
    cover = (result.lower <= values) & (values <= result.upper)
    std = result.covariance.std * result.terms.scale
    check = record(truth, held_out, args.rotor_mount, f"tracking-{index}")
    identified = replay(result.plant, check, args.rotor_mount)
    true = replay(truth, check, args.rotor_mount)
    rms = np.sqrt(np.mean((identified[:, 0:2] - true[:, 0:2]) ** 2, axis=0))
    return {"plant": index, "labels": list(result.terms.labels),
            "relative_error": error.tolist(), "covered": cover.tolist(),
            "half_width": ((result.upper - result.lower) / 2 / values).tolist(),
            "z": ((result.estimates - values) / std).tolist(),
            "t_quantile": result.covariance.t_quantile,
            "channels": list(result.channels),
            "validation_rms_rad": rms.tolist(), "wall_seconds": wall,
            "iterations": result.iterations, "rollouts": result.rollouts,
            "converged": result.converged}


def summarise(rows: list, settings: dict) -> dict:
    """The study's figures over the plants measured."""
    errors = np.abs(np.concatenate([r["relative_error"] for r in rows]))
    covered = np.concatenate([r["covered"] for r in rows])
    validation = np.array([max(r["validation_rms_rad"]) for r in rows])
    walls = np.array([r["wall_seconds"] for r in rows])
    by_label: dict = {}
    for r in rows:
        for label, hit in zip(r["labels"], r["covered"], strict=True):
            by_label.setdefault(label, []).append(hit)
    return {**settings, "measured": len(rows),
            "median_relative_error": float(np.median(errors)),
            "worst_relative_error": float(np.max(errors)),
            "coverage": float(np.mean(covered)), "cases": int(covered.size),
            "coverage_by_constant": {k: float(np.mean(v)) for k, v in by_label.items()},
            "validation_rms_worst_rad": float(np.max(validation)),
            "validation_rms_median_rad": float(np.median(validation)),
            "wall_seconds_median": float(np.median(walls)),
            "wall_seconds_max": float(np.max(walls)),
            "not_converged": int(sum(not r["converged"] for r in rows))}


def main() -> None:
    """Run the study and print (and optionally write) its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=20)
    parser.add_argument("--rotor-mount", choices=("base", "link"), default="base")
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=2027)
    parser.add_argument("--no-current", action="store_true",
                        help="identify from the angles alone (no current channel)")
    parser.add_argument("--out", default=None)
    parser.add_argument("--checkpoint", type=pathlib.Path, default=None,
                        help="append each plant's figures to this JSON-lines file; resume "
                             "from it")
    args = parser.parse_args()
    settings = _settings(args)
    done = _done(args.checkpoint, settings)
    design = design_experiment(DesignSettings(duration_s=args.duration))
    held_out = get_scenario("tracking")
    _, plants = draw_plants(args.plants, 0.2, args.seed, fields=ALL_BUT_GEOMETRY)
    rows = []
    for index, truth in enumerate(plants):
        row = done.get(index)
        if row is None:
            row = study_plant(index, truth, design, held_out, args)
            if args.checkpoint is not None:
                with open(args.checkpoint, "a", encoding="utf-8") as handle:
                    handle.write(json.dumps({"settings": settings, **row}) + "\n")
        rows.append(row)
        error = np.abs(row["relative_error"])
        cover = np.array(row["covered"])
        print(f"plant {index:2d}: worst |error| {error.max():.2e} "
              f"({row['labels'][int(np.argmax(error))]}), covered "
              f"{int(cover.sum())}/{cover.size}, validation RMS "
              f"{max(row['validation_rms_rad']):.2e} rad, {row['wall_seconds']:.1f} s"
              f"{'' if row['converged'] else ', not converged'}", flush=True)
    summary = summarise(rows, settings)
    print(json.dumps(summary, indent=1))
    if args.out:
        with open(args.out, "w", encoding="utf-8") as handle:
            json.dump({"summary": summary, "plants": rows}, handle, indent=1)


if __name__ == "__main__":
    main()
