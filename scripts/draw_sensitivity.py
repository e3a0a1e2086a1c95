"""Which constants' errors cost the shipped tracking controllers their accuracy, and how.

    python scripts/draw_sensitivity.py [--kinds t1 it2 pd] [--spread 0.2] [--draws 200]

For each shipped deployable tracking controller, on the twin (the tuning plant, equal
to MuJoCo to rounding for these controllers), with the feed-forward from the nominal
model as in the acceptance figures:

* one constant of one joint at a time scaled by ``1 ± spread`` (``Kb`` with ``Km``,
  as :func:`flexjoint_mj.uncertainty.draw_plants` scales them), sorted by the MRSE it
  causes, each with its *offset share* after the 0.5 s start: ``|mean e| / mean |e|``
  of the worse joint, near 1 when the error is a steady offset (what an integral of
  the error removes) and near 0 when it oscillates about the reference;
* the median MRSE over ``--draws`` plants with every such constant drawn at once
  (the acceptance figure, the same draws).

A controller that has no integral of the error answers a torque-gain error (``Km``,
``R``, a mass: the gravity and feed-forward torque scale with them) with an offset
proportional to it; this script shows how much of the draws' median that is.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from flexjoint_mj import uncertainty
from flexjoint_mj.acceptance import SETTLE_S
from flexjoint_mj.controllers import shipped_controller
from flexjoint_mj.params import PAPER_PLANT
from flexjoint_mj.scenarios import get_scenario
from flexjoint_mj.twin import ControllerBatch, simulate_batch

KINDS = ("t1", "it2", "pd")
DRAW_SEED = 2026  # the acceptance figures' draws (flexjoint_mj.acceptance.tracking_figures)


def one_at_a_time(spread: float) -> list[tuple[str, object]]:
    """Return (label, plant) for every constant, joint and sign (``Kb`` follows ``Km``)."""
    plants = []
    for name in uncertainty.ALL_BUT_GEOMETRY:
        for joint in (0, 1):
            for factor in (1.0 - spread, 1.0 + spread):
                scaled = {}
                for field in (name, "Kb") if name == "Km" else (name,):
                    pair = list(getattr(PAPER_PLANT, field))
                    pair[joint] *= factor
                    scaled[field] = tuple(pair)
                label = f"{name}{joint + 1} x{factor:g}"
                plants.append((label, dataclasses.replace(PAPER_PLANT, **scaled)))
    return plants


def offset_share(error: np.ndarray, after: np.ndarray) -> float:
    """``|mean e| / mean |e|`` after the start, of the joint with the larger mean |e|."""
    tail = error[after]
    joint = int(np.argmax(np.mean(np.abs(tail), axis=0)))
    return float(abs(np.mean(tail[:, joint])) / np.mean(np.abs(tail[:, joint])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    parser.add_argument("--spread", type=float, default=0.2)
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--top", type=int, default=8, help="constants listed per kind")
    args = parser.parse_args()
    scenario = get_scenario("tracking")
    cases = one_at_a_time(args.spread)
    _, drawn = uncertainty.draw_plants(args.draws, args.spread, DRAW_SEED, PAPER_PLANT,
                                       uncertainty.ALL_BUT_GEOMETRY)
    print(f"tracking, twin, feed-forward from the nominal model; one constant at a time "
          f"x(1 ± {args.spread:g}), then {args.draws} draws of all at once")
    for kind in args.kinds:
        controller = shipped_controller(kind, "tracking")
        plants = [PAPER_PLANT] + [plant for _, plant in cases]
        batch = ControllerBatch.from_controllers([controller] * len(plants))
        result = simulate_batch(batch, scenario, params=plants, record=True,
                                feedforward_model=PAPER_PLANT)
        time_s = result.trajectory(0).time_s
        after = time_s >= SETTLE_S
        order = np.argsort(-np.asarray(result.mrse[1:]))
        sample = simulate_batch(ControllerBatch.from_controllers([controller] * args.draws),
                                scenario, params=list(drawn), feedforward_model=PAPER_PLANT)
        print(f"{kind}: nominal MRSE {result.mrse[0]:.2e} rad; median over the draws "
              f"{np.median(sample.mrse):.2e} rad")
        for index in order[:args.top]:
            label = cases[index][0]
            share = offset_share(result.trajectory(index + 1).error, after)
            print(f"  {label:<12} MRSE {result.mrse[index + 1]:.2e} rad, offset share "
                  f"{share:.2f}")


if __name__ == "__main__":
    main()
