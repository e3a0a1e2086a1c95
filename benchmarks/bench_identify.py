"""Speed of identification and of the excitation design; the two solvers side by side.

    python benchmarks/bench_identify.py [--solvers]

Records the designed 30 s excitation once on MuJoCo (a plant drawn with ±20 % on every
constant but the geometry, the realistic sensors, the shipped tracking PD), then times

- ``identify --design``'s work (``design_experiment``), target 10 s;
- one identification of the run (``identify``: linear start, identifiability check,
  coarse and fine output-error passes, sandwich covariance), target 30 s on 2 cores;
- with ``--solvers``: the same identification with ``mujoco.minimize.least_squares`` in
  place of scipy's, with the final cost, iterations and worst relative error of each.

Wall times on a shared machine move with its load: the CPU time of this process is
printed beside them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from flexjoint_mj.closed_loop import run as closed_loop_run
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.identification.design import design_experiment
from flexjoint_mj.identification.fit import identify
from flexjoint_mj.identification.measurement import MeasurementModel
from flexjoint_mj.identification.parameters import DEFAULT_CANDIDATES, Terms, terms_of
from flexjoint_mj.identification.runs import check_run
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.plant import MujocoPlant
from flexjoint_mj.sensors import REALISTIC
from flexjoint_mj.uncertainty import ALL_BUT_GEOMETRY, draw_plants


def _clock():
    return time.perf_counter(), time.process_time()


def _since(start) -> tuple[float, float]:
    wall, cpu = _clock()
    return wall - start[0], cpu - start[1]


def main() -> None:
    """Print the timings."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solvers", action="store_true",
                        help="also run the fit with mujoco.minimize")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    design_experiment()  # compile / load the kernels once
    start = _clock()
    design = design_experiment()
    wall, cpu = _since(start)
    print(f"design (30 s experiment): {wall:.2f} s wall, {cpu:.2f} s CPU "
          f"(condition number {design.condition_number:.3g})")
    truth = draw_plants(1, 0.2, 5, fields=ALL_BUT_GEOMETRY)[1][0]
    trajectory = closed_loop_run(MujocoPlant(truth), shipped_controller("pd", "tracking"),
                                 design.scenario, feedforward_model=PAPER_PLANT,
                                 sensors=REALISTIC)
    run = check_run("excitation", {"time_s": trajectory.time_s,
                                   "voltage": trajectory.voltage,
                                   **trajectory.run_channels()})
    datasheet = PAPER_PLANT.replace(R=truth.R, L=truth.L, Km=truth.Km, Kb=truth.Kb)
    terms = Terms(terms_of(DEFAULT_CANDIDATES), datasheet)
    measurement = MeasurementModel.from_sensors(REALISTIC)
    for solver in ("scipy", "mujoco") if args.solvers else ("scipy",):
        start = _clock()
        result = identify([run], terms, measurement, solver=solver)
        wall, cpu = _since(start)
        error = np.abs(result.estimates / result.terms.values(truth) - 1.0)
        print(f"identify, 30 s run, {solver}: {wall:.2f} s wall, {cpu:.2f} s CPU, "
              f"{result.iterations} Jacobians, {result.rollouts} rollouts, cost "
              f"{result.cost:.6g}, worst relative error {error.max():.2e} "
              f"({result.terms.labels[int(np.argmax(error))]})")


if __name__ == "__main__":
    main()
