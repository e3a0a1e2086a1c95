"""End-to-end wall time of the paper-size tuning (Simulation 3: 150 particles x 100 iterations).

Runs ``python -m flexjoint_mj.tune`` as a user would, in a fresh process (import,
loading the cached numba kernels, the swarm, the MuJoCo re-check, writing the files),
for each controller asked for, and prints the wall time, the swarm's own time, the
best cost and the tuning plant / per-step MuJoCo gap. The target is 40 s on the twin
with the default (deployable) objective and the default (adaptive) integration (the
adaptive integration, when it replaced 0.5 ms RK4, was allowed 60 s); a tune on
MuJoCo itself (``--plant mujoco``) has none and is reported. The kernels are
compiled (or their cache loaded) once beforehand, outside the timing, as any run
after the first finds them cached.

Times are wall-clock seconds of this machine (shared with other jobs while measured:
figures are noisy). Run: ``python benchmarks/bench_tune.py [--controller it2 t1]
[--plant twin mujoco] [--objective deployable] [--iterations N] [--seed N]``; with
``--iterations`` below 100 the time is also scaled to 100 iterations (the swarm's cost
per iteration shrinks as particles settle, so the scaled figure is an upper bound).

``--cpu`` instead runs the swarm in this process with each integrator (the adaptive
scheme and 0.5 ms RK4) and reports its CPU seconds, all threads together: on a machine
busy with other jobs the figure that moves least, and divided by the core count the
wall time the swarm would take on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

TARGET_S = {"twin": 40.0, "mujoco": None}  # s: paper-size deployable swarm end to end, per plant


def run_tune(kind: str, particles: int, iterations: int, seed: int, folder: pathlib.Path,
             plant: str = "twin", objective: str = "deployable") -> tuple[float, dict]:
    """Wall seconds of one ``tune`` command, and its JSON report."""
    report = folder / f"{kind}.json"
    command = [sys.executable, "-m", "flexjoint_mj.tune", "--controller", kind,
               "--particles", str(particles), "--iterations", str(iterations),
               "--seed", str(seed), "--json", str(report), "--plant", plant,
               "--objective", objective, "--out", str(folder / f"{kind}-best.json")]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start, json.loads(report.read_text())


def cpu_seconds(kind: str, particles: int, iterations: int, seed: int, plant: str,
                objective: str, integrator: str) -> tuple[float, float, float]:
    """CPU and wall seconds of the swarm in this process, and its best cost."""
    from flexjoint_mj.objectives import objective as make_objective
    from flexjoint_mj.scenarios import get_scenario
    from flexjoint_mj.tuning import tune_controller

    goal = make_objective(objective)
    feedforward = "flatness" if objective == "deployable" else "none"
    settings = dict(particles=particles, iterations=iterations, seed=seed, objective=goal,
                    feedforward=feedforward, plant=plant, integrator=integrator)
    tune_controller(kind, get_scenario("setpoint"), **{**settings, "particles": 2,
                                                      "iterations": 1})
    start_cpu, start_wall = time.process_time(), time.perf_counter()
    outcome = tune_controller(kind, get_scenario("setpoint"), **settings)
    return (time.process_time() - start_cpu, time.perf_counter() - start_wall,
            float(outcome.pso.fun))


def main_cpu(args) -> None:
    """The ``--cpu`` comparison of the integrators."""
    cores = os.cpu_count() or 1
    scale = 100 / args.iterations
    print(f"swarm in process, {args.particles} particles x {args.iterations} iterations, "
          f"seed {args.seed}, {args.objective} objective, set point (10 s): CPU s of all "
          f"threads (wall s on this machine); 'idle' = CPU / {cores} cores, scaled to 100 "
          "iterations")
    for plant in args.plant:
        for kind in args.controller:
            cells = {integrator: cpu_seconds(kind, args.particles, args.iterations, args.seed,
                                             plant, args.objective, integrator)
                     for integrator in args.integrators}
            target = TARGET_S[plant]
            line = f"  {plant:<6} {kind:<4}"
            for integrator, (cpu, wall, best) in cells.items():
                idle = cpu / cores * scale
                verdict = "" if target is None or integrator != "ark" else (
                    f", {'within' if idle <= target else 'OVER'} {target:g} s")
                line += (f"  {integrator}: {cpu:7.1f} ({wall:6.1f}) best {best:.5f}, idle "
                         f"estimate {idle:.0f} s{verdict};")
            if len(cells) == 2:
                line += f"  ratio {cells['ark'][0] / cells['rk4'][0]:.2f}x"
            print(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", nargs="+", default=["it2", "t1"],
                        choices=("t1", "it2", "pd"))
    parser.add_argument("--particles", type=int, default=150)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plant", nargs="+", default=["twin"], choices=("twin", "mujoco"))
    parser.add_argument("--objective", default="deployable", choices=("paper", "deployable"))
    parser.add_argument("--cpu", action="store_true",
                        help="CPU seconds in process, adaptive against RK4 (see above)")
    parser.add_argument("--integrators", nargs="+", default=["rk4", "ark"],
                        choices=("rk4", "ark"), help="with --cpu: the integrators to compare")
    args = parser.parse_args()
    if args.cpu:
        main_cpu(args)
        return
    with tempfile.TemporaryDirectory() as folder:
        folder = pathlib.Path(folder)
        for plant in args.plant:
            for kind in args.controller:  # compile or load the cache outside the timing
                run_tune(kind, 2, 1, 0, folder, plant, args.objective)
        scale = 100 / args.iterations
        print(f"tune, {args.particles} particles x {args.iterations} iterations, seed "
              f"{args.seed}, {args.objective} objective, set point (10 s), fresh process "
              "each:")
        for plant in args.plant:
            for kind in args.controller:
                wall, report = run_tune(kind, args.particles, args.iterations, args.seed,
                                        folder, plant, args.objective)
                check = report["mujoco_check"]
                per_run = 1e3 * report["wall_seconds"] / report["evaluations"]
                target = TARGET_S[plant]
                estimate = wall if scale == 1 else report["wall_seconds"] * scale
                verdict = ("" if target is None else
                           f" ({'within' if estimate <= target else 'OVER'} {target:g} s)")
                scaled = "" if scale == 1 else f", about {estimate:.0f} s at 100 iterations"
                print(f"  {plant:<6} {kind:<4} end to end {wall:7.1f} s{scaled}{verdict}, "
                      f"swarm {report['wall_seconds']:6.1f} s = {per_run:.2f} ms per particle "
                      f"and iteration (runs capped at their particle's best stop early); "
                      f"best cost {report['best_cost']:.6f} rad, MRSE "
                      f"{check['mrse_twin']:.6f} on the tuning plant, {check['mrse_mujoco']:.6f} "
                      f"per step on MuJoCo (gap {100 * check['relative_gap']:+.2g} %)")


if __name__ == "__main__":
    main()
