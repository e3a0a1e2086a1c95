"""identify beside mujoco.sysid on the same recording, for what mujoco.sysid can express.

    python scripts/identify_peer.py [--duration 10] [--seed 5]

mujoco.sysid (MuJoCo >= 3.5) fits parameters of a MuJoCo model to recorded sensor
data by rolling the model out with the recorded controls. Our arm's model is MuJoCo's
mechanics plus a motor-electrics layer in Python (the armature current and the tanh
Coulomb friction), which a pure MuJoCo rollout does not run. What MuJoCo itself can
express is the model with its ``dcmotor`` actuators (the terminal voltage as control,
one constant for Kt = Ke, the inductance left out here because a 1 ms step cannot
integrate the 0.6 ms armature lag) and the Coulomb friction as each joint's
``frictionloss`` (MuJoCo's constraint-based dry friction in place of the tanh law).
On the designed excitation recorded on MuJoCo through the realistic sensors (a plant
drawn with ±20 % on every constant but the geometry), both fit the rotor inertia J, the
rotor damping B, the stiffness K and the link damping b of each joint from the paper's
values, every other constant given at the truth's; the script prints both results
beside the truth.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import sysid

from flexjoint_mj.closed_loop import run as closed_loop_run
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.identification.design import DesignSettings, design_experiment
from flexjoint_mj.identification.fit import identify
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import Terms, terms_of
from flexjoint_mj.identification.runs import check_run
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import MujocoPlant
from flexjoint_mj.plant.mjcf import build_spec
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants

FIELDS = ("J", "B", "K", "b")
_TRANSVERSE = 0.6  # the MJCF's rotor inertia across its axis, a fraction of the axial one


def _modifier(field: str, joint: int):
    number = joint + 1

    def apply(spec, parameter):
        value = float(parameter.value[0])
        if field == "K":
            spec.tendon(f"spring{number}").stiffness = [value, 0.0, 0.0]
        elif field == "b":
            spec.joint(f"joint{number}").damping = [value, 0.0, 0.0]
        elif field == "B":
            spec.joint(f"rotor{number}").damping = [value, 0.0, 0.0]
        else:
            spec.body(f"rotor{number}").inertia = [_TRANSVERSE * value, value,
                                                   _TRANSVERSE * value]
    return apply


def peer_spec(start, truth) -> mujoco.MjSpec:
    """The arm as MuJoCo alone expresses it, with angle sensors."""
    spec = build_spec(start.replace(L=(1e-9, 1e-9)), electrics="dcmotor", scene=False,
                      timestep=1e-3)
    for joint in (0, 1):
        spec.joint(f"joint{joint + 1}").frictionloss = truth.c[joint]
        spec.actuator(f"motor{joint + 1}").set_to_dcmotor(
            motorconst=[truth.Km[joint], truth.Kb[joint]], resistance=truth.R[joint],
            inductance=[0.0, 0.0])
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for name, joint in (("q1", "joint1"), ("q2", "joint2"), ("qm1", "rotor1"),
                        ("qm2", "rotor2")):
        spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)
    return spec


def run_peer(run, start, truth):
    """mujoco.sysid's fit of FIELDS; returns the estimates and the wall time."""
    spec = peer_spec(start, truth)
    model = spec.compile()
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    for name, value in (("joint1", run.q_measured[0, 0]), ("joint2", run.q_measured[0, 1]),
                        ("rotor1", run.qm_measured[0, 0]), ("rotor2", run.qm_measured[0, 1])):
        qpos[model.joint(name).qposadr[0]] = value
    initial = sysid.create_initial_state(model, qpos, np.zeros(model.nv), data.act)
    times = run.time_s - run.time_s[0]
    control = sysid.TimeSeries(times, run.voltage)
    sensors = sysid.TimeSeries.from_names(
        times, np.concatenate([run.q_measured, run.qm_measured], axis=1), model)
    params = sysid.ParameterDict()
    for field in FIELDS:
        for joint in (0, 1):
            nominal = getattr(start, field)[joint]
            params.add(sysid.Parameter(f"{field}{joint + 1}", nominal=nominal,
                                       min_value=0.2 * nominal, max_value=5.0 * nominal,
                                       modifier=_modifier(field, joint)))
    sequences = sysid.ModelSequences("arm", spec, "excitation", initial, control, sensors)
    residual = sysid.build_residual_fn(models_sequences=[sequences])
    started = time.perf_counter()
    fitted, _ = sysid.optimize(initial_params=params, residual_fn=residual,
                               optimizer="mujoco")
    wall = time.perf_counter() - started
    return {f"{f}[joint {j + 1}]": float(fitted[f"{f}{j + 1}"].value[0])
            for f in FIELDS for j in (0, 1)}, wall


def main() -> None:
    """Record, fit with both, print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    truth = draw_plants(1, 0.2, args.seed, fields=ALL_BUT_GEOMETRY)[1][0]
    design = design_experiment(DesignSettings(duration_s=args.duration))
    trajectory = closed_loop_run(MujocoPlant(truth), shipped_controller("pd", "tracking"),
                                 design.scenario, feedforward_model=PAPER_PLANT,
                                 sensors=REALISTIC)
    run = check_run("excitation", {"time_s": trajectory.time_s,
                                   "voltage": trajectory.voltage,
                                   **trajectory.run_channels()})
    start = truth.replace(**{field: getattr(PAPER_PLANT, field) for field in FIELDS})
    terms = Terms(terms_of(FIELDS), start)
    started = time.perf_counter()
    ours = identify([run], terms, MeasurementModel.from_sensors(REALISTIC))
    ours_wall = time.perf_counter() - started
    peer, peer_wall = run_peer(run, start, truth)
    print(f"{args.duration:g} s excitation, seed {args.seed}; identify {ours_wall:.1f} s, "
          f"mujoco.sysid {peer_wall:.1f} s")
    print(f"{'constant':<12} {'truth':>12} {'identify':>12} {'error':>9} "
          f"{'mujoco.sysid':>13} {'error':>9}")
    for label, value, estimate in zip(terms.labels, terms.values(truth), ours.estimates,
                                      strict=True):
        other = peer[label]
        print(f"{label:<12} {value:>12.6g} {estimate:>12.6g} {estimate / value - 1:>9.2e} "
              f"{other:>13.6g} {other / value - 1:>9.2e}")


if __name__ == "__main__":
    main()
