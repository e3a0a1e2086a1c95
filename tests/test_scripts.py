"""The analysis scripts behind the documented figures: their pieces, and that they run."""

from __future__ import annotations

import dataclasses
import importlib.util
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

from flexjoint_mj import uncertainty
from flexjoint_mj.params import PAPER_PLANT

SCRIPTS = pathlib.Path(__file__).resolve().parents[1] / "scripts"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _changed(plant) -> dict[str, tuple[float, float]]:
    return {field.name: getattr(plant, field.name) for field in dataclasses.fields(plant)
            if getattr(plant, field.name) != getattr(PAPER_PLANT, field.name)}


def test_one_at_a_time_scales_one_constant_of_one_joint_kb_with_km():
    cases = _load("draw_sensitivity").one_at_a_time(0.2)
    assert len(cases) == 4 * len(uncertainty.ALL_BUT_GEOMETRY)  # two joints, two signs
    for label, plant in cases:
        name, joint, factor = re.fullmatch(r"(\w+?)([12]) x([\d.]+)", label).groups()
        joint, factor = int(joint) - 1, float(factor)
        changed = _changed(plant)
        # Kb takes Km's factor, as draw_plants scales them.
        assert set(changed) == ({"Km", "Kb"} if name == "Km" else {name}), label
        for field, pair in changed.items():
            nominal = getattr(PAPER_PLANT, field)
            assert pair[joint] == nominal[joint] * factor and pair[1 - joint] == nominal[1 - joint]


def test_the_offset_share_is_one_for_an_offset_and_near_zero_for_a_sine():
    time_s = np.linspace(0.0, 10.0, 10001)
    after = time_s >= 0.5
    share = _load("draw_sensitivity").offset_share
    offset = np.column_stack([np.full_like(time_s, -2e-3), 1e-4 * np.sin(time_s)])
    assert share(offset, after) == pytest.approx(1.0)  # joint 1, the larger, is constant
    # A whole number of periods after 0.5 s: |mean| / mean|.| of a sine is 0 (to the
    # sampling's 1e-3), whichever joint is larger.
    swing = np.column_stack([1e-4 * np.ones_like(time_s),
                             3e-3 * np.sin(2 * np.pi * (time_s - 0.5) / 0.95)])
    assert share(swing, after) < 1e-3


def test_draw_sensitivity_runs_and_prints_each_kinds_ranking():
    done = subprocess.run([sys.executable, str(SCRIPTS / "draw_sensitivity.py"), "--kinds",
                           "pd", "--draws", "4", "--top", "3"],
                          capture_output=True, text=True, check=True, timeout=300)
    lines = done.stdout.strip().splitlines()
    assert lines[1].startswith("pd: nominal MRSE") and len(lines) == 5
    assert all("offset share" in line for line in lines[2:])


def test_the_targets_table_prints_lists_of_counts():
    short = _load("deployable_targets")._short
    assert short([2, 4]) == "[2, 4]" and short([86.81, 79.2]) == "[86.8, 79.2]"
    assert short(0.0016941) == "0.00169" and short(3) == "3"
