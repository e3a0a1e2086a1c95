"""Trajectory plots: written as real PNGs, overlaid runs, atomic on failure."""

import numpy as np
import pytest

from flexjoint_mj.plots import plot_runs, save_figure
from flexjoint_mj.trajectory import Trajectory


def _run(scale: float) -> Trajectory:
    t = np.linspace(0.0, 2.0, 201)
    q = np.stack([1.0 - np.exp(-3 * t), 0.5 * (1.0 - np.exp(-2 * t))], axis=1) * scale
    state = np.zeros((t.size, 10))
    state[:, 0:2] = q
    state[:, 8:10] = np.cos(t)[:, None]
    voltage = 40.0 * np.exp(-t)[:, None] * np.ones(2)
    return Trajectory(
        time_s=t, q_ref=np.ones((t.size, 2)), dq_ref=np.zeros((t.size, 2)), state=state,
        measured=np.zeros((t.size, 4)), voltage=voltage, controller_voltage=voltage,
        fuzzy_inputs=None, scenario="setpoint",
    )


def test_overlaid_runs_write_a_non_blank_png(tmp_path):
    import matplotlib.image

    path = tmp_path / "sub" / "runs.png"
    figure = plot_runs({"t1": _run(1.0), "it2": _run(0.9)}, title="set-point")
    save_figure(figure, path)
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 500 and image.shape[1] > 800
    # Non-blank: a white page has std 0; curves, text and grids give plenty.
    assert image[..., :3].std() > 0.05
    # 4 rows x 2 joints, each with one line per run (+ the reference in row 0).
    axes = figure.axes
    assert len(axes) == 8
    assert len(axes[0].get_lines()) == 3
    assert [p.name for p in path.parent.iterdir()] == ["runs.png"]


def test_failed_save_leaves_no_file(tmp_path):
    class Broken:
        def savefig(self, *args, **kwargs):
            raise RuntimeError("no canvas")

    with pytest.raises(RuntimeError):
        save_figure(Broken(), tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments_refused(tmp_path):
    with pytest.raises(ValueError, match="at least one run"):
        plot_runs({})
    with pytest.raises(ValueError, match=".png"):
        save_figure(plot_runs({"t1": _run(1.0)}), tmp_path / "x.jpg")
