"""Print each controller's figures under what the nominal model does not know (and --json FILE).

    python scripts/robustness_targets.py [--kinds t1,it2,pd,lqr] [--params FILE ...]
        [--observer] [--draws 200] [--json FILE]

Every case runs on MuJoCo (the compiled loop, the adaptive integrator) through the
realistic sensors, with the controller's own model the paper's plant and the error in the
plant only: the tracking reference; the paper's pulse train (Simulation 4) at 1 and 4 V;
a 1 kg tip payload (``examples/plant-payload.json``); the rotor inertias J x0.8 and x1.2;
the motor constants changed at t = 5 s (R x1.3, Km = Kb x0.9; the per-step loop, which
moves the state onto a second plant there); a start 0.6 / -0.4 rad away from the
reference; 1e-5 rad of link-encoder noise; ``--draws`` plants with +-20 % on every
non-geometric constant; a 5 ms measurement delay the controller is told of, and a
2 ms one it is not. ``--observer`` runs the fuzzy and PD kinds on the default observer
(:mod:`flexjoint_mj.observer`); the LQR kind always has one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

import numpy as np

from flexjoint_mj import closed_loop
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.kinds.files import load_controller
from flexjoint_mj.metrics import mrse
from flexjoint_mj.observer import ObserverSettings
from flexjoint_mj.params import PAPER_PLANT, read_plant_file
from flexjoint_mj.plant import MujocoPlant
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.signals import Disturbance
from flexjoint_mj.twin import ControllerBatch, simulate_batch
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants

SETTLED_S = 0.5
BAND_V = 0.5
TARGETS = {
    "nominal": "MRSE <= 1.3e-3; max|e| after 0.5 s <= 4e-3; TV <= 300 V; <= 12 reversals; "
               "no saturation after 0.5 s",
    "pulse 1 V": "MRSE <= 2e-3; max|e| <= 5e-3; TV <= 400 V",
    "pulse 4 V": "MRSE <= 2.5e-3; max|e| <= 1.2e-2; TV <= 400 V",
    "payload 1 kg": "MRSE <= 5e-3; max|e| <= 2e-2",
    "J x0.8, x1.2": "MRSE <= 1.05 x nominal",
    "motors change at 5 s": "max|e| from 6 s <= 5e-3",
    "start 0.6/-0.4 rad off": "max|e| after the plan <= 1e-2; MRSE within 3e-3 of the plan's",
    "link noise 1e-5 rad": "TV <= 350 V",
    "draws +-20 %": "median MRSE <= 2e-3, worst <= 3e-3, worst max|e| <= 1.5e-2, "
                    "no saturation after 0.5 s",
    "delay": "told 5 ms: MRSE <= 2e-3; unknown 2 ms: stable, MRSE <= 3e-3",
}


def _figures(result, index: int, settled: int) -> dict:
    error = result.q_ref - result.state[index][:, 0:2]
    voltage = result.voltage[index]
    saturated = np.abs(voltage[settled:]) >= PAPER_PLANT.voltage_limit
    return {"mrse": float(result.mrse[index]),
            "max_error_after_0.5s": float(np.max(np.abs(error[settled:]))),
            "max_error": float(np.max(np.abs(error))),
            "total_variation_v": result.total_variation[index].round(1).tolist(),
            "reversals": result.reversals[index].astype(int).tolist(),
            "saturated_after_0.5s": int(np.count_nonzero(np.any(saturated, axis=-1))),
            "failed": bool(result.failed[index])}


def _batch_case(controller, scenario, **kwargs) -> dict:
    batch = ControllerBatch.from_controllers([controller])
    result = simulate_batch(batch, scenario, plant="mujoco", record=True,
                            feedforward_model=PAPER_PLANT, **kwargs)
    return _figures(result, 0, int(round(SETTLED_S / scenario.control_period_s)))


class _SwitchingPlant:
    """MuJoCo plant whose constants change at a sample: the state moves onto a second one."""

    def __init__(self, before, after, switch_step: int) -> None:
        self.plants, self.switch, self.steps = (before, after), switch_step, 0
        self.control_period = before.control_period
        self.params = before.params

    def reset(self, x0):
        self.steps = 0
        return self.plants[0].reset(x0)

    def step(self, u):
        if self.steps == self.switch:
            self.plants[1].reset(self.plants[0].state)
        self.steps += 1
        return self.plants[1 if self.steps > self.switch else 0].step(u)


def _changing_motors(controller, scenario) -> dict:
    changed = dataclasses.replace(PAPER_PLANT, R=tuple(1.3 * v for v in PAPER_PLANT.R),
                                  Km=tuple(0.9 * v for v in PAPER_PLANT.Km),
                                  Kb=tuple(0.9 * v for v in PAPER_PLANT.Kb))
    period = scenario.control_period_s
    switch = int(round(5.0 / period))
    plant = _SwitchingPlant(MujocoPlant(PAPER_PLANT, control_period=period),
                            MujocoPlant(changed, control_period=period), switch)
    trajectory = closed_loop.run(plant, controller, scenario, sensors=REALISTIC,
                                 feedforward_model=PAPER_PLANT)
    error = trajectory.q_ref - trajectory.state[:, 0:2]
    after = int(round(6.0 / period))
    return {"max_error_from_6s": float(np.nanmax(np.abs(error[after:]))),
            "mrse": float(mrse(trajectory.error)), "diverged": trajectory.diverged}


def _offset_start(controller, scenario) -> dict:
    from flexjoint_mj.observer import planned_states
    from flexjoint_mj.start_plan import plan_start

    start = dataclasses.replace(scenario, q0=(0.6, -0.4))
    figures = _batch_case(controller, start, sensors=REALISTIC)
    planned = planned_states("flatness+start", start, PAPER_PLANT)
    plan = plan_start(start.reference_derivatives(4), start.initial_state(PAPER_PLANT),
                      start.control_period_s, PAPER_PLANT)
    batch = ControllerBatch.from_controllers([controller])
    result = simulate_batch(batch, start, plant="mujoco", record=True, sensors=REALISTIC,
                            feedforward_model=PAPER_PLANT)
    _, q_ref, _ = start.sampled_reference()
    error = q_ref - result.state[0][:, 0:2]
    end = int(round(plan.duration_s / start.control_period_s))
    plan_mrse = float(np.mean(np.sqrt(np.sum((q_ref - planned[:, 0:2]) ** 2, axis=-1))))
    return {"mrse": figures["mrse"], "plan_alone_mrse": plan_mrse,
            "plan_duration_s": plan.duration_s,
            "max_error_after_plan": float(np.max(np.abs(error[end:])))}


def _draws(controller, scenario, draws: int) -> dict:
    _, plants = draw_plants(draws, 0.2, seed=2024, fields=ALL_BUT_GEOMETRY)
    batch = ControllerBatch.from_controllers([controller] * draws)
    result = simulate_batch(batch, scenario, plant="mujoco", params=list(plants),
                            record=True, sensors=REALISTIC, feedforward_model=PAPER_PLANT)
    settled = int(round(SETTLED_S / scenario.control_period_s))
    rows = [_figures(result, i, settled) for i in range(draws)]
    mrse = np.array([r["mrse"] for r in rows])
    return {"median_mrse": float(np.median(mrse)), "worst_mrse": float(np.max(mrse)),
            "worst_max_error": float(max(r["max_error"] for r in rows)),
            "worst_max_error_after_0.5s": float(max(r["max_error_after_0.5s"] for r in rows)),
            "saturated_after_0.5s": int(sum(r["saturated_after_0.5s"] > 0 for r in rows)),
            "failed": int(sum(r["failed"] for r in rows))}


def measure(controller, draws: int) -> dict:
    """Every case of the module docstring for one controller."""
    scenario = get_scenario("tracking")
    payload = read_plant_file(pathlib.Path(__file__).parents[1] / "examples"
                              / "plant-payload.json")
    report = {"nominal": _batch_case(controller, scenario, sensors=REALISTIC)}
    for amplitude in (1.0, 4.0):
        report[f"pulse {amplitude:g} V"] = _batch_case(
            controller, scenario, sensors=REALISTIC, disturbance=Disturbance(amplitude))
    report["payload 1 kg"] = _batch_case(controller, scenario, sensors=REALISTIC,
                                         params=payload)
    for factor in (0.8, 1.2):
        plant = dataclasses.replace(PAPER_PLANT, J=tuple(factor * v for v in PAPER_PLANT.J))
        report[f"J x{factor:g}"] = _batch_case(controller, scenario, sensors=REALISTIC,
                                               params=plant)
    report["motors change at 5 s"] = _changing_motors(controller, scenario)
    report["start 0.6/-0.4 rad off"] = _offset_start(controller, scenario)
    noisy = dataclasses.replace(REALISTIC, name="realistic+noise", link_noise_rad=1e-5,
                                noise_seed=3)
    report["link noise 1e-5 rad"] = _batch_case(controller, scenario, sensors=noisy)
    report["draws +-20 %"] = _draws(controller, scenario, draws)
    observer = getattr(controller, "observer", None)
    if observer is not None:
        told = dataclasses.replace(controller, observer=dataclasses.replace(observer,
                                                                            delay_s=5e-3))
        report["delay 5 ms told"] = _batch_case(told, scenario, sensors=REALISTIC,
                                                delay_s=5e-3)
    report["delay 2 ms unknown"] = _batch_case(controller, scenario, sensors=REALISTIC,
                                               delay_s=2e-3)
    return report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", default="t1,it2,pd,lqr")
    parser.add_argument("--params", nargs="*", type=pathlib.Path, default=[])
    parser.add_argument("--observer", action="store_true")
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    controllers = {}
    for kind in filter(None, args.kinds.split(",")):
        controllers[kind] = shipped_controller(kind, "tracking")
    for path in args.params:
        controllers[path.stem] = load_controller(path)
    if args.observer:
        controllers = {name: (c if getattr(c, "observer", None) is not None else
                              dataclasses.replace(c, observer=ObserverSettings(),
                                                  feedforward="flatness+start"))
                       for name, c in controllers.items()}
    report = {}
    for name, controller in controllers.items():
        report[name] = measure(controller, args.draws)
        print(f"{name}:")
        for case, figures in report[name].items():
            print(f"  {case:<26} {json.dumps(figures)}")
        sys.stdout.flush()
    print("targets:")
    for case, target in TARGETS.items():
        print(f"  {case:<26} {target}")
    if args.json is not None:
        args.json.write_text(json.dumps({"targets": TARGETS, "figures": report}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
