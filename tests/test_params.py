"""PlantParams: the paper's numbers, validation, round trip."""

import dataclasses
import math

import pytest

from flexjoint_mj.params import PAPER_PLANT, PER_JOINT_FIELDS, PlantParams


def test_paper_values_tables_1_and_2():
    # Exact equality: these are the paper's printed numbers, copied, not computed.
    assert PAPER_PLANT.m == (1.0, 2.0)
    assert PAPER_PLANT.l == (1.0, 1.0)
    assert PAPER_PLANT.lc == (0.5, 0.5)
    assert PAPER_PLANT.I == (0.12, 0.25)
    assert PAPER_PLANT.b == (1.0, 1.0)
    assert PAPER_PLANT.c == (5.0, 5.0)
    assert PAPER_PLANT.R == (1.6, 1.6)
    assert PAPER_PLANT.L == (0.001, 0.001)
    assert PAPER_PLANT.Kb == (0.26, 0.26)
    assert PAPER_PLANT.Km == PAPER_PLANT.Kb
    assert PAPER_PLANT.J == (0.0002, 0.0002)
    assert PAPER_PLANT.B == (0.001, 0.001)
    assert PAPER_PLANT.r == (0.02, 0.02)
    assert PAPER_PLANT.K == (500.0, 500.0)
    assert PAPER_PLANT.g == 9.81
    assert PAPER_PLANT.voltage_limit == 40.0
    assert PAPER_PLANT.coulomb_eps == 1e-3


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_PLANT.g = 0.0  # type: ignore[misc]


def test_scalar_broadcasts_to_both_joints():
    assert PlantParams(R=2.0).R == (2.0, 2.0)
    assert PlantParams(m=(3, 4)).m == (3.0, 4.0)


@pytest.mark.parametrize("name", ["m", "l", "lc", "I", "R", "L", "Kb", "Km", "J", "r", "K"])
@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_non_positive_refused_with_field_name(name, bad):
    with pytest.raises(ValueError, match=rf"PlantParams\.{name}\[joint 2\]"):
        PlantParams(**{name: (1.0, bad)})


@pytest.mark.parametrize("bad", [math.nan, math.inf, "abc", None, (1.0, 2.0, 3.0)])
def test_malformed_refused(bad):
    with pytest.raises(ValueError, match=r"PlantParams\.K"):
        PlantParams(K=bad)


@pytest.mark.parametrize(
    "changes, field",
    [({"voltage_limit": 0.0}, "voltage_limit"), ({"coulomb_eps": -1e-3}, "coulomb_eps"),
     ({"g": -9.81}, "g"), ({"b": (-1.0, 1.0)}, r"b\[joint 1\]")],
)
def test_scalar_fields_validated(changes, field):
    with pytest.raises(ValueError, match=rf"PlantParams\.{field}"):
        PlantParams(**changes)


def test_zero_friction_and_exact_sign_allowed():
    params = PlantParams(b=0.0, c=0.0, B=0.0, coulomb_eps=0.0, g=0.0)
    assert params.coulomb_eps == 0.0


def test_dict_round_trip_and_unknown_key():
    params = PAPER_PLANT.replace(K=(400.0, 450.0))
    assert PlantParams.from_dict(params.to_dict()) == params
    with pytest.raises(ValueError, match="unknown plant parameter"):
        PlantParams.from_dict({"mass": 1.0})
    assert set(PER_JOINT_FIELDS) <= set(params.to_dict())
