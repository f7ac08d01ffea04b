"""Command-line values that used to pass through to a wrong or misleading outcome: a --c or
--penalty so large that path costs overflow (reported as cells with P(S) = 1, or exit 0 with
no paths), and a team too large for the exact scores answered with the library's advice."""

from __future__ import annotations

import json

import pytest

from tests.uavthreat.cli.errors import one_error_line


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["plan", "--scenario", "tiny", "--c", "1e308"], "--c"),
        (["plan", "--scenario", "tiny", "--n-uavs", "2", "--penalty", "1e300"], "--penalty"),
        (["compare", "--scenario", "barrier", "--episodes", "10", "--c", "1e308"], "--c"),
    ],
)
def test_cli_bad_values__a_cost_that_could_overflow_is_refused(tmp_path, capsys, argv, flag):
    line = one_error_line(capsys, [*argv, "--out", tmp_path / "o"])
    assert f"argument {flag}" in line and "[0, 1e+200]" in line
    assert "P(S) = 1" not in line
    assert not (tmp_path / "o").exists()


def test_cli_bad_values__sweep_config_c_that_could_overflow_is_refused(tmp_path, capsys):
    cfg = tmp_path / "s.json"
    cfg.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": [1], "episodes": 10, "c": 1e308}))
    line = one_error_line(capsys, ["sweep", "--config", cfg, "--local", "--out", tmp_path / "o"])
    assert "config key 'c'" in line and "1e+200" in line


def test_cli_bad_values__compare_team_too_large_for_exact_scores_gives_flags(tmp_path, capsys):
    argv = ["compare", "--scenario", "paper", "--episodes", "0", "--n-uavs", "30"]
    argv += ["--strategies", "sequential-penalty", "--no-progress", "--out", tmp_path / "o"]
    line = one_error_line(capsys, argv)
    assert "--n-uavs 30" in line and "--episodes N > 0" in line
    assert "monte_carlo(" not in line
