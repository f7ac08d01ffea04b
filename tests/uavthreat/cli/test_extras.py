"""Every command works with only the extras it needs: ``uavthreat --help`` and the planning
commands without the ``rl`` extra (stable-baselines3, torch), and a command whose extra is
missing says which one to install. The extras are hidden from a subprocess by an import hook."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
HIDE = """
import importlib.abc, sys
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in {hidden!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, Hide())
from uavthreat.cli import main
sys.exit(main(sys.argv[1:]))
"""
RL = ("stable_baselines3", "sb3_contrib", "torch", "torchrl", "tensordict", "ray")
COMMANDS = ("plan", "demo", "compare", "sweep", "train", "evaluate", "benchmark-rl", "serve")


def uavthreat(tmp_path, *argv: str, hidden=RL) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", HIDE.format(hidden=tuple(hidden)), *argv],
        cwd=tmp_path,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_extras__help_of_every_command_needs_no_rl_extra(tmp_path):
    assert uavthreat(tmp_path, "--help").returncode == 0
    for command in COMMANDS:
        done = uavthreat(tmp_path, command, "--help")
        assert done.returncode == 0, (command, done.stderr)
        assert "usage: uavthreat " + command in done.stdout


def test_extras__planning_runs_without_the_rl_extra(tmp_path):
    done = uavthreat(tmp_path, "plan", "--scenario", "tiny", "--out", str(tmp_path / "plan"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "plan" / "plan.json").is_file()


@pytest.mark.parametrize(
    "argv, hidden, extra",
    [
        (["train", "--scenario", "tiny", "--timesteps", "8", "--out", "run"], RL, "rl"),
        (["serve", "--port", "0"], ("starlette", "uvicorn"), "web"),
    ],
)
def test_extras__a_missing_extra_is_named(tmp_path, argv, hidden, extra):
    done = uavthreat(tmp_path, *argv, hidden=hidden)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uavthreat: error:")
    assert f"needs the {extra!r} extra" in lines[0] and f"-e '.[{extra}]'" in lines[0]
    assert not (tmp_path / "run").exists()  # refused before anything is written
