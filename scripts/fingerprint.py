"""Print a fingerprint of the package's numerical behaviour as JSON (exact floats, hex).

Run before and after a change that must not alter any number (a refactor), then
compare the two files: every value is written with ``float.hex`` so that equality
means bit for bit. It covers the shipped tunings on every scenario on the twin
(with and without disturbance, delay and a perturbed plant), the shipped deployable
set on its own scenarios on the twin and on MuJoCo, the per-step loops on the analytic
and MuJoCo plants, the presets, and one short swarm per kind.

    python scripts/fingerprint.py > before.json
    ... change ...
    python scripts/fingerprint.py > after.json && cmp before.json after.json

Across machines or builds the numbers are not owed to the bit (docs/reproducibility.md):
``--compare A.json B.json`` prints, for each group of keys (``twin/it2/tracking``,
``loop/mujoco``, ``tune/pd``, ...), how many values differ and the largest relative
difference, so that what is machine-bound shows apart from what carries.

``--integrator rk4`` runs every plant with the fixed 0.5 ms RK4 of the first releases
(the default is the plants' own default): its output is comparable with that of a
version from before the adaptive scheme.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np


def _hex(values) -> list[str]:
    return [float(v).hex() for v in np.asarray(values, dtype=float).ravel()]


def _group(key: str) -> str:
    parts = key.split("/")
    return "/".join(parts[:3] if parts[0] in ("twin", "loop", "deployable") else parts[:2])


def compare(first: dict, second: dict) -> list[tuple[str, int, int, float]]:
    """Per group of keys: values compared, values that differ, largest relative difference.

    The relative difference of two values is ``|a - b| / max(|a|, |b|)``: 0 where they
    are equal (both NaN included), 1 where only one is finite.
    """
    rows: dict[str, list[float]] = {}
    for key in sorted(set(first) | set(second)):
        if key not in first or key not in second:
            raise ValueError(f"{key!r} is in one fingerprint only: compare runs of one version")
        a = np.array([float.fromhex(v) for v in first[key]])
        b = np.array([float.fromhex(v) for v in second[key]])
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(a - b) / np.maximum(np.abs(a), np.abs(b))
        rel = np.where(same, 0.0, np.where(np.isfinite(rel), rel, 1.0))
        rows.setdefault(_group(key), []).extend(rel.tolist())
    return [(group, len(values), int(np.count_nonzero(values)), max(values))
            for group, values in rows.items()]


def _deployable(out: dict, chosen: dict) -> None:
    """The shipped deployable set, each on its scenario as it ships (its sensors too)."""
    import flexjoint_mj.controllers as controllers_module

    folder = controllers_module.TUNED_DIR / "deployable"
    if not folder.is_dir():  # the first release had no deployable set
        return
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.sensors import SensorSettings
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    for path in sorted(folder.glob("*/*.json")):
        controller = controllers_module.load_controller(path)
        settings = json.loads(path.read_text())["meta"].get("settings", {})
        sensors = (SensorSettings.from_dict(settings["sensors"]) if "sensors" in settings
                   else None)
        batch = ControllerBatch.from_controllers([controller])
        for plant in ("twin", "mujoco"):
            result = simulate_batch(batch, get_scenario(path.parent.name), record=True,
                                    sensors=sensors, plant=plant, **chosen)
            key = f"deployable/{path.parent.name}/{path.stem}/{plant}"
            out[key + "/mrse"] = _hex(result.mrse)
            out[key + "/state_last"] = _hex(result.state[..., -1, :])
            out[key + "/voltage_sum"] = _hex(np.nansum(result.voltage, axis=(-2, -1)))


def main() -> int:
    parser = argparse.ArgumentParser(description="Fingerprint of the package's numbers.")
    parser.add_argument("--integrator", choices=("auto", "ark", "rk4"), default=None,
                        help="the plants' integrator (default: their own default)")
    parser.add_argument("--compare", nargs=2, metavar=("A.json", "B.json"),
                        help="compare two fingerprints group by group instead of making one")
    args = parser.parse_args()
    if args.compare:
        first, second = (json.loads(pathlib.Path(path).read_text()) for path in args.compare)
        print(f"{'group':34} {'values':>6} {'differ':>6} {'max rel. diff':>13}")
        for group, count, differ, worst in compare(first, second):
            print(f"{group:34} {count:6d} {differ:6d} {worst:13.2e}")
        return 0
    # Versions before the adaptive scheme take no integrator keyword: pass none unless asked.
    chosen = {} if args.integrator is None else {"integrator": args.integrator}

    from flexjoint_mj.closed_loop import run
    from flexjoint_mj.fuzzy.presets import preset
    from flexjoint_mj.params import PAPER_PLANT
    from flexjoint_mj.plant import AnalyticPlant, MujocoPlant
    from flexjoint_mj.scenarios import get_scenario, with_duration
    from flexjoint_mj.signals import Disturbance
    from flexjoint_mj.twin import ControllerBatch, simulate_batch

    out: dict[str, object] = {}
    shipped = {"t1": ("t1", {}), "it2": ("it2", {}), "pd": ("pd", {}),
               "pd-gravity": ("pd", {"gravity_compensation": True})}
    import flexjoint_mj.controllers as controllers_module

    controllers = {}
    for name in shipped:
        path = controllers_module.TUNED_DIR / f"{name}.json"
        if not path.is_file():  # the second release keeps them in the paper set
            path = controllers_module.TUNED_DIR / "paper" / f"{name}.json"
        controllers[name] = controllers_module.load_controller(path)
    plants = [PAPER_PLANT, PAPER_PLANT.replace(m=(1.1, 1.9), K=(450.0, 560.0))]
    for name, controller in controllers.items():
        settings = {}
        if controller.kind == "it2":
            settings["type_reduction"] = controller.type_reduction
        if controller.kind == "pd":
            settings["gravity_compensation"] = controller.gravity_compensation
        batch = ControllerBatch.from_controllers([controller, controller], **settings)
        for scenario_name in ("setpoint", "tracking", "sine"):
            scenario = get_scenario(scenario_name)
            for amplitude, delay in ((0.0, 0.0), (4.0, 0.0), (0.0, 0.2)):
                disturbance = Disturbance(amplitude) if amplitude else None
                result = simulate_batch(batch, scenario, disturbance=disturbance,
                                        delay_s=delay, params=plants, record=True, **chosen)
                key = f"twin/{name}/{scenario_name}/A{amplitude}/d{delay}"
                out[key + "/mrse"] = _hex(result.mrse)
                out[key + "/state_last"] = _hex(result.state[..., -1, :])
                out[key + "/voltage_sum"] = _hex(np.nansum(result.voltage, axis=(-2, -1)))
        short = with_duration(get_scenario("tracking"), 3.0)
        for plant_name, plant in (("analytic", AnalyticPlant(**chosen)),
                                  ("mujoco", MujocoPlant(**chosen))):
            trajectory = run(plant, controller, short)
            out[f"loop/{plant_name}/{name}/state_last"] = _hex(trajectory.state[-1])
            out[f"loop/{plant_name}/{name}/voltage"] = _hex(
                np.sum(trajectory.voltage, axis=0))
    _deployable(out, chosen)
    for reading in ("table3", "table3-inverse-k2"):
        for kind in ("t1", "it2"):
            batch = ControllerBatch.from_controllers([preset(reading, kind)])
            result = simulate_batch(batch, get_scenario("setpoint"), **chosen)
            out[f"preset/{reading}/{kind}"] = _hex(result.mrse)
    try:
        from flexjoint_mj.tuning import tune_controller
    except ImportError:  # the first release kept the tuning driver in the twin
        from flexjoint_mj.twin.tuning import tune_controller

    for kind in ("t1", "it2", "pd"):
        outcome = tune_controller(kind, with_duration(get_scenario("setpoint"), 2.0),
                                  particles=12, iterations=4, seed=3, **chosen)
        out[f"tune/{kind}/history"] = _hex(outcome.pso.history)
        out[f"tune/{kind}/vector"] = _hex(outcome.vector)
    json.dump(out, sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
