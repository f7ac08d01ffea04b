"""Reproducers of command-line defects: each must be one ``uavthreat: error:`` line, exit 2.

Also ``--chunk-size`` (passed to ``monte_carlo``) and the refusal of a sweep without cells.
"""

from __future__ import annotations

import json

import pytest

from tests.uavthreat.cli.errors import one_error_line
from uavthreat.cli import parser as cli
from uavthreat.experiments import comparison as compare
from uavthreat.experiments import sweeps as sweep
from uavthreat.experiments.model_eval import check_model_config
from uavthreat.experiments.sweeps import SweepConfigError, load_config, parse_config, read_records
from uavthreat.experiments.sweeps.records import SweepRecordError
from uavthreat_env.evaluation import monte_carlo
from uavthreat_env.scenarios import make_scenario

TINY = {"scenarios": ["tiny"], "n_uavs": 1, "strategies": ["same"], "episodes": 20}


def write(path, data) -> str:
    path.write_text(json.dumps(data))
    return str(path)


# ----------------------------------------------------------------------------- plan
@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("origin=5", ["origin=5", "list of 2 ints"]),
        ("walls=3", ["walls=3", "true or false"]),
        ("rows=[1,2]", ["rows", "an int"]),
        ("p_max=NaN", ["p_max", "finite"]),
        ("grid=[1]", ["grid", "a string"]),
        ("rows=" + "[" * 50000, ["--set", "nested too deeply"]),
        ("rows=" + "9" * 5000, ["--set", "digits"]),
        ("rows=9223372036854775808", ["rows=9223372036854775808", "64 bits"]),
        ("origin=[1, -9223372036854775809]", ["origin", "64 bits"]),
    ],
)
def test_cli_errors__set_value_of_the_wrong_type(tmp_path, capsys, value, words):
    argv = ["plan", "--scenario", "random-areas", "--set", value, "--out", tmp_path / "o"]
    line = one_error_line(capsys, argv)
    for w in words:
        assert w in line
    assert not (tmp_path / "o").exists()


def test_cli_errors__argparse_errors_are_one_line(tmp_path, capsys):
    line = one_error_line(capsys, ["compare", "--n-uavs", "-3", "--out", tmp_path])
    assert "compare: argument --n-uavs" in line and "see uavthreat compare --help" in line
    assert "give a command" in one_error_line(capsys, [])


def test_cli_errors__out_that_cannot_be_created(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    line = one_error_line(capsys, ["plan", "--scenario", "tiny", "--out", tmp_path / "f/sub"])
    assert "--out" in line and "cannot be created" in line


@pytest.mark.parametrize(
    "command",
    [
        ["plan", "--scenario", "tiny"],
        ["compare"],
        ["demo"],
        ["train", "--scenario", "tiny", "--timesteps", "300"],  # had written into the cwd
    ],
)
def test_cli_errors__empty_out_is_refused_and_the_working_directory_kept(
    tmp_path, capsys, monkeypatch, command
):
    """``--out ""`` (an unset shell variable) once wrote the outputs over the working
    directory's own files."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plan.json").write_text("precious")
    line = one_error_line(capsys, [*command, "--out", ""])
    assert "--out ''" in line and "is empty" in line
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    assert (tmp_path / "plan.json").read_text() == "precious"


def test_cli_errors__out_that_cannot_be_written_is_refused_before_any_output(capsys):
    """An --out that exists but takes no files (here /proc/self, even for root) had met the
    first output's write: a raw OSError naming a temporary file."""
    import os

    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc on this system")
    line = one_error_line(capsys, ["plan", "--scenario", "tiny", "--out", "/proc/self"])
    assert "--out '/proc/self' cannot be created or written" in line


BIG = "1" + "0" * 30


@pytest.mark.parametrize(
    "argv, words",
    [
        (["evaluate", "--model", "m", "--vin-rounds", BIG], "above 2147483647"),
        (["evaluate", "--model", "m", "--vin-rounds", "0"], "'0' is not >= 1"),
        (["compare", "--episodes", BIG, "--out", "o"], "above 2147483647"),
        (["sweep", "--config", "c.json", "--local", "--workers", BIG, "--out", "o"], "above"),
        (["serve", "--host", ""], "--host '' is empty"),
    ],
)
def test_cli_errors__counts_beyond_the_machine_and_an_empty_host(capsys, argv, words):
    """A 10**30 --vin-rounds had crashed in numba, --workers in multiprocessing, --episodes
    ran until killed; --host '' had served on every interface."""
    assert words in one_error_line(capsys, argv)


# ---------------------------------------------------------------------------- sweep
def test_cli_errors__sweep_config_nested_50k_deep(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text('{"scenarios": ' + "[" * 50000 + "]" * 50000 + "}")
    line = one_error_line(capsys, ["sweep", "--config", path, "--local", "--out", tmp_path / "o"])
    assert str(path) in line and "nested too deeply" in line


def test_cli_errors__sweep_config_not_utf8_names_the_file(tmp_path, capsys):
    path = tmp_path / "latin.json"
    path.write_bytes('{"scenarios": ["café"]}'.encode("latin-1"))
    line = one_error_line(capsys, ["sweep", "--config", path, "--local", "--out", tmp_path / "o"])
    assert str(path) in line and "not UTF-8" in line and "byte 19" in line


def test_cli_errors__sweep_config_odd_keys_and_params(tmp_path, capsys):
    with pytest.raises(SweepConfigError, match="unknown key"):
        parse_config({**TINY, 1: 2, None: 3})  # keys of mixed types (YAML allows them)
    with pytest.raises(SweepConfigError, match=r"params.origin=5"):
        parse_config({**TINY, "scenarios": [{"name": "random-areas", "params": {"origin": 5}}]})
    with pytest.raises(SweepConfigError, match=r"params.rows\[0\]=nan is not a finite"):
        parse_config({**TINY, "scenarios": [{"name": "random-areas", "params": {"rows": [float("nan")]}}]})  # fmt: skip
    with pytest.raises(SweepConfigError, match="nested too deeply"):
        parse_config({**TINY, "scenarios": [{"name": "tiny", "params": {"x": [[[[[[[[[1]]]]]]]]]}}]})  # fmt: skip
    path = write(tmp_path / "p.json", {**TINY, "scenarios": [{"name": "random-areas", "params": {"rows": -3}}]})  # fmt: skip
    line = one_error_line(capsys, ["sweep", "--config", path, "--local", "--out", tmp_path / "o"])
    assert "random-areas(rows=-3) cannot be built" in line and "rows=-3" in line
    assert not (tmp_path / "o" / "sweep.csv").exists()


def test_cli_errors__sweep_without_cells_is_refused(tmp_path, capsys):
    path = write(tmp_path / "zero.json", {**TINY, "n_uavs": [1, 2], "k": [3, 4]})
    line = one_error_line(capsys, ["sweep", "--config", path, "--local", "--out", tmp_path / "o"])
    assert "no cells" in line and "k [3, 4]" in line and "n_uavs [1, 2]" in line
    assert not (tmp_path / "o" / "cells.jsonl").exists()
    cfg = sweep.SweepConfig(scenarios=parse_config(TINY).scenarios, strategies=("same",), n_uavs=(1,), k=(2,))  # fmt: skip
    with pytest.raises(SweepConfigError, match="no cells"):  # built directly, not parsed
        sweep.run_sweep(cfg, tmp_path / "d", backend="local")


def test_cli_errors__sweep_records_name_taken_by_a_directory(tmp_path, capsys):
    """A directory named cells.jsonl had given a raw '[Errno 21] Is a directory'."""
    (tmp_path / "o" / "cells.jsonl").mkdir(parents=True)
    path = write(tmp_path / "c.json", TINY)
    line = one_error_line(capsys, ["sweep", "--config", path, "--local", "--out", tmp_path / "o"])
    assert "cells.jsonl' is not a file, where the command writes one" in line


@pytest.mark.parametrize(
    ("line", "words"),
    [
        ('{"cell_id": [1]}', ["line 1", "no string 'cell_id'"]),
        ("[1, 2]", ["line 1", "JSON list"]),
        ("not json", ["line 1", "not JSON"]),
        ('"\\ud800" \xff', ["line 1", "not JSON"]),
    ],
)
def test_cli_errors__corrupt_records_are_refused(tmp_path, capsys, line, words):
    out = tmp_path / "o"
    out.mkdir()
    (out / "cells.jsonl").write_bytes(line.encode("utf-8", "surrogatepass") + b"\n")
    config = write(tmp_path / "c.json", TINY)
    msg = one_error_line(capsys, ["sweep", "--config", config, "--local", "--out", out])
    for w in [str(out / "cells.jsonl"), *words]:
        assert w in msg
    assert (out / "cells.jsonl").read_bytes().startswith(line.encode("utf-8", "surrogatepass"))
    with pytest.raises(SweepRecordError):
        read_records(out / "cells.jsonl")


def test_cli_errors__a_record_that_does_not_match_its_cell_is_refused(tmp_path, capsys):
    config = write(tmp_path / "c.json", TINY)
    out = tmp_path / "o"
    assert cli.main(["sweep", "--config", config, "--local", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    good = json.loads((out / "cells.jsonl").read_text())
    for change, words in [
        ({"strategy": "disjoint"}, "strategy differ"),
        ({"monte_carlo": {"p_at_least": {}}}, "'monte_carlo' has no p_at_least['1']"),
        ({"exact": [1]}, "'exact' is not an object"),
        ({"note": 5}, "'note' is not text"),
    ]:
        (out / "cells.jsonl").write_text(json.dumps({**good, **change}) + "\n")
        msg = one_error_line(capsys, ["sweep", "--config", config, "--local", "--out", out])
        assert good["cell_id"] in msg and words in msg and "delete that line" in msg


def test_cli_errors__sweep_chunk_size_flag_and_key(tmp_path, capsys):
    config = write(tmp_path / "c.json", {**TINY, "chunk_size": 5})
    out = tmp_path / "o"
    argv = ["sweep", "--config", config, "--local", "--out", str(out), "--quiet", "--no-figure"]
    assert cli.main(argv + ["--chunk-size", "7"]) == 0
    rec = json.loads((out / "cells.jsonl").read_text())
    assert rec["chunk_size"] == 7
    sc = make_scenario("tiny", model="latent")
    direct = monte_carlo(sc, rec["paths"], 20, seed=rec["mc_seed"], chunk_size=7)
    assert rec["monte_carlo"] == direct.to_dict()
    assert load_config(config).chunk_size == 5
    capsys.readouterr()
    assert "--chunk-size" in one_error_line(capsys, argv + ["--chunk-size", "0"])
    assert "chunk_size" in one_error_line(
        capsys, ["sweep", "--config", write(tmp_path / "z.json", {**TINY, "chunk_size": 0})]
    )


# -------------------------------------------------------------------------- compare
def test_cli_errors__compare_chunk_size_reaches_monte_carlo(tmp_path, capsys):
    sc = make_scenario("tiny")
    res = compare.compare_strategies(sc, 2, 1, 300, seed=4, strategies=["same"], chunk_size=7)
    direct = monte_carlo(sc, res[0].paths, 300, seed=4, chunk_size=7)
    assert res[0].monte_carlo.to_dict() == direct.to_dict()
    with pytest.raises(ValueError, match="chunk_size=0"):
        compare.compare_strategies(sc, 2, 1, 10, chunk_size=0)
    out = tmp_path / "o"
    argv = ["compare", "--scenario", "tiny", "--n-uavs", "2", "--episodes", "300", "--mc-seed", "4"]
    argv += ["--strategies", "same", "--chunk-size", "7", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    data = json.loads((out / "compare.json").read_text())
    assert data["chunk_size"] == 7 and data["strategies"][0]["monte_carlo"] == direct.to_dict()
    for bad in ("0", "-2", "1.5", "x"):
        assert "--chunk-size" in one_error_line(capsys, argv[:-4] + ["--chunk-size", bad])


# ------------------------------------------------------------------------- evaluate
def test_cli_errors__evaluate_config_without_scenario_is_refused(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"PK not really")
    full = {"format": "uavthreat-train-config", "version": 1, "algo": "ppo", "scenario": "tiny",
            "scenario_kwargs": {}, "n_uavs": 1, "observation": "local"}  # fmt: skip
    (run / "config.json").write_text(json.dumps({k: v for k, v in full.items() if k != "scenario"}))
    line = one_error_line(capsys, ["evaluate", "--model", run / "model.zip"])
    assert str(run / "config.json") in line and "['scenario']" in line
    # version 2 keeps the team size and observation under "sim": found there, missing elsewhere
    v2 = {"format": "uavthreat-train-config", "version": 2, "algo": "ppo", "scenario": "tiny",
          "scenario_kwargs": {}, "sim": {"n_uavs": 1}}  # fmt: skip
    (run / "config.json").write_text(json.dumps(v2))
    line = one_error_line(capsys, ["evaluate", "--model", run / "model.zip"])
    assert "['observation']" in line
    (run / "config.json").write_bytes(b'{"scenario": "caf\xe9"}')
    assert "not UTF-8" in one_error_line(capsys, ["evaluate", "--model", run])
    (run / "config.json").write_text(
        json.dumps({**full, "scenario": "random-areas", "scenario_kwargs": {"walls": 2}})
    )
    with pytest.raises(ValueError, match="walls=2"):
        check_model_config(run)
    (run / "config.json").write_text(json.dumps({**full, "n_uavs": "two"}))
    assert "n_uavs='two'" in one_error_line(capsys, ["evaluate", "--model", run])
    line = one_error_line(capsys, ["evaluate", "--model", run, "--scenario", "random-areas",
                                   "--set", "origin=5"])  # fmt: skip
    assert "origin=5" in line


def test_cli_errors__a_map_too_large_for_memory_is_refused_in_one_line(tmp_path, capsys):
    argv = ["plan", "--scenario", "random-areas", "--set", "rows=1000000", "--set", "cols=1000000"]
    code = cli.main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    # refused before anything is allocated (the grid's cell limit), not by running out of memory
    assert code == 2 and "Traceback" not in err and len(err.splitlines()) == 1
    assert err.startswith("uavthreat: error: rows=1000000, cols=1000000") and "MAX_CELLS" in err


@pytest.mark.parametrize(
    "argv, blocked, kept",
    [
        (["plan", "--scenario", "tiny", "--n-uavs", "2"], "plan.json", "plan.png"),
        (["plan", "--scenario", "tiny", "--save-scenario"], "scenario.npz", "plan.png"),
        (["compare", "--scenario", "tiny", "--n-uavs", "1", "--episodes", "0"], "compare.png", "compare.csv"),
        (["demo"], "summary.csv", "summary.md"),
    ],
)  # fmt: skip
def test_cli_errors__an_output_name_taken_by_a_directory_stops_before_any_output(
    tmp_path, capsys, argv, blocked, kept
):
    """plan.png was replaced by the new plan before plan.json (a directory) failed: a set
    of outputs half old and half new."""
    (tmp_path / blocked).mkdir()
    (tmp_path / kept).write_text("the earlier run's")
    line = one_error_line(capsys, [*argv, "--out", tmp_path])
    assert f"{blocked}' is not a file, where the command writes one" in line
    assert (tmp_path / kept).read_text() == "the earlier run's"


@pytest.mark.parametrize(
    "argv, words",
    [
        (["plan", "--scenario", "random-areas", "--set", "rows=8", "--set", "rows=9"], "--set rows is given twice"),
        (["plan", "--scenario", "random-areas", "--set", "seed=3", "--seed", "4"], "--seed 4 and --set seed=3"),
        (["compare", "--set", "model=independent", "--model", "latent"], "--model latent and --set model='independent'"),
        (["compare", "--strategies", "same", "same"], "names 'same' twice"),
        (["train", "--hp", "gamma=0.9", "--hp", "gamma=0.8"], "--hp gamma is given twice"),
        (["train", "--sim", "threat_speed=0.1", "--sim", "threat_speed=0.2"], "--sim threat_speed is given twice"),
    ],
)  # fmt: skip
def test_cli_errors__a_setting_given_twice_is_refused(tmp_path, capsys, argv, words):
    """The last of two values had won without a word."""
    assert words in one_error_line(capsys, [*argv, "--out", tmp_path / "o"])
    assert not (tmp_path / "o").exists()


def test_cli_errors__benchmark_rl_model_mode_refuses_protocol_seeds(tmp_path, capsys):
    """--seeds had been ignored without a word when comparing trained models."""
    argv = ["benchmark-rl", "--model", tmp_path, "--seeds", "3", "--out", tmp_path / "o"]
    assert "--seeds applies to the benchmark protocol" in one_error_line(capsys, argv)
