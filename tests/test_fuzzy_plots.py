"""Figures: the files are real, non-blank PNGs, written atomically."""

import os

import numpy as np
import pytest
from matplotlib import image

from flexjoint_mj.fuzzy import preset
from flexjoint_mj.fuzzy.plots import plot_control_surface, plot_membership

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _check_png(path):
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    pixels = image.imread(path)
    assert pixels.ndim == 3 and pixels.shape[0] > 200 and pixels.shape[1] > 200
    # Non-blank: many distinct colours, not one flat background.
    flat = pixels[..., :3].reshape(-1, 3)
    assert np.unique(np.round(flat, 2), axis=0).shape[0] > 20
    assert flat.std() > 0.05


@pytest.mark.parametrize("kind", ["t1", "it2"])
@pytest.mark.parametrize("draw", [plot_membership, plot_control_surface])
def test_figures_are_written(tmp_path, kind, draw):
    path = tmp_path / f"{draw.__name__}-{kind}.png"
    draw(preset("table3", kind), path)
    _check_png(path)
    assert os.listdir(tmp_path) == [path.name]  # the temporary file was renamed


def test_single_joint_and_footprint_shading(tmp_path):
    joint = preset("table4", "it2").joints[0]
    plot_membership(joint, tmp_path / "joint.png", title="joint 1")
    _check_png(tmp_path / "joint.png")
    plot_control_surface(joint, tmp_path / "surface.png", resolution=21)
    _check_png(tmp_path / "surface.png")


def test_bad_target_refused(tmp_path):
    with pytest.raises(ValueError, match="give a FuzzyController or a JointController"):
        plot_membership(object(), tmp_path / "x.png")
    assert os.listdir(tmp_path) == []
