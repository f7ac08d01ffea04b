"""``uavthreat train --hp KEY=VALUE`` and ``--seed`` out of range: one line naming the flag as
typed and the value, exit code 2, and nothing written to ``--out`` (the config is checked, and
the model built, before ``config.json`` and ``checkpoints/`` are written)."""

from __future__ import annotations

import pytest

from tests.uavthreat.cli.errors import one_error_line


@pytest.mark.parametrize(
    "extra, words",
    [
        # the audit's cases: SB3's AssertionError, MaskablePPO's UnboundLocalError, the
        # imitation learner's internal name, torch's and numpy's messages without the flag
        (["--hp", "n_steps=0"], "--hp n_steps=0 is out of range"),
        (["--hp", "batch_size=0"], "--hp batch_size=0 is out of range"),
        (["--algo", "maskable-ppo", "--hp", "n_steps=0"], "--hp n_steps=0 is out of range"),
        (["--hp", "maps_per_round=0"], "--hp maps_per_round=0 is out of range"),
        (["--hp", "learning_rate=-1"], "--hp learning_rate=-1 is out of range"),
        (["--seed", "18446744073709551616"], "--seed=18446744073709551616 is out of range"),
        (["--seed", "-1"], "--seed=-1 is out of range"),
        (
            ["--algo", "ppo", "--engine", "sb3", "--hp", "batch_size=1"],
            "--hp batch_size=1 is out of range",
        ),
        (["--algo", "dqn", "--hp", "batch_size=0"], "--hp batch_size=0 is out of range"),
        (["--algo", "ppo", "--engine", "sb3", "--hp", "gamma=2"], "--hp gamma=2 is out of range"),
        (
            ["--algo", "ppo", "--engine", "sb3", "--n-episodes", "1", "--hp", "n_steps=1"],
            "--hp n_steps=1 with 1",
        ),
        # the batched engine (the default of --algo ppo) names its settings the same way
        (["--algo", "ppo", "--hp", "n_steps=0"], "--hp n_steps=0 is out of range"),
        (["--algo", "ppo", "--seed", "-1"], "--seed=-1 is out of range"),
    ],
)
def test_train_hyperparameters__out_of_range_is_one_line_naming_the_flag(
    tmp_path, capsys, extra, words
):
    out = tmp_path / "run"
    argv = ["train", "--scenario", "tiny", "--timesteps", "64", "--no-progress", "--out", out]
    line = one_error_line(capsys, [*argv, *extra])
    assert words in line and "give " in line, line
    assert not out.exists()  # no config.json, no checkpoints/
