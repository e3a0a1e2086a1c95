"""The type check of the public layers (the files [tool.mypy] lists in pyproject.toml)."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

mypy = pytest.importorskip("mypy", reason="mypy is in the test extra: pip install -e '.[test]'")


@pytest.mark.slow
def test_the_public_layers_type_check(tmp_path):
    # A cache of its own: a shared one could be another checkout's or another mypy's.
    done = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "cache")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Success: no issues found" in done.stdout


def test_the_type_check_covers_what_a_user_imports():
    import tomllib

    files = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["files"]
    for name in ("flexjoint_mj/__init__.py", "flexjoint_mj/params.py", "flexjoint_mj/kinds",
                 "flexjoint_mj/fuzzy", "flexjoint_mj/simulation.py", "flexjoint_mj/tuning.py"):
        assert name in files, name
    assert all((ROOT / name).exists() for name in files)
