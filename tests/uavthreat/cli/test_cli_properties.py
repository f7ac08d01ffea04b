"""Property-based bad-input suite for the ``uavthreat`` command line (hypothesis).

Every command but ``train`` gets generated bad option values (``--set KEY=VALUE`` of the wrong
type, NaN, huge numbers, negative counts, unknown keys, bad scenario names and paths), and the
sweep config reader gets generated malformed structures, wrong types per key, deep nesting,
non-UTF-8 bytes and corrupt ``cells.jsonl`` lines. ``uavthreat.cli.parser.main`` runs in-process.

The property: exit code 2 and ONE line on stderr, ``uavthreat: error: ...``, naming the bad
option or key, or exit 0 (a correct result); never a traceback, never a hang (an alarm
interrupts a run longer than :data:`LIMIT` seconds), never a partial file in ``--out``.

Set ``UAVTHREAT_FUZZ_LOG=FILE`` to append one line per generated input (category, exit code).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import pathlib
import signal
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from tests.scratch import example_dir
from uavthreat.cli import parser as cli
from uavthreat.experiments.sweeps import CONFIG_KEYS
from uavthreat.experiments.sweeps import runners as sweep_runners

LIMIT = 30  # [s] per generated input: more is a hang
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EXAMPLES = examples(
    int(os.environ.get("UAVTHREAT_FUZZ_EXAMPLES", "30"))
)  # per test; more for a long hunt
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int):
    def alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def log(category: str, code: int) -> None:
    path = os.environ.get("UAVTHREAT_FUZZ_LOG")
    if path:
        with open(path, "a") as fh:
            fh.write(f"{category} {code}\n")


def assert_complete(out: pathlib.Path) -> None:
    """Every file in ``out`` is whole: no temporary file, each parses as its kind."""
    if not out.exists():
        return
    for f in out.rglob("*"):
        if f.is_dir():
            continue
        assert not f.name.startswith("."), f"temporary file left: {f}"
        data = f.read_bytes()
        if f.suffix == ".json":
            json.loads(data)
        elif f.suffix == ".jsonl":
            assert data.endswith(b"\n") or not data
            for line in data.splitlines():
                if line.strip():  # blank lines are skipped by the reader
                    json.loads(line)
        elif f.suffix == ".csv":
            list(csv.reader(data.decode().splitlines()))
        elif f.suffix == ".png":
            assert data.startswith(PNG_MAGIC) and data[-12:-4] == b"\x00\x00\x00\x00IEND"[-8:]


def run(capsys, category: str, argv: list, names: list[str], out: pathlib.Path | None = None):
    """Run ``uavthreat argv``; check the property; return the exit code."""
    with time_limit(LIMIT):
        code = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    log(category, code)
    assert "Traceback" not in captured.err
    assert code in (0, 2), (argv, code, captured.err)
    if code == 2:
        lines = captured.err.splitlines()
        assert len(lines) == 1, (argv, captured.err)
        assert lines[0].startswith("uavthreat: error: "), (argv, lines[0])
        assert any(n in lines[0] for n in names), (argv, names, lines[0])
    if out is not None:
        assert_complete(out)
    return code


# ---------------------------------------------------------------- generated values
HUGE = st.one_of(
    st.integers(min_value=2**63, max_value=2**200), st.integers(max_value=-(2**63), min_value=-(2**200))
)  # fmt: skip
SPECIAL_FLOATS = st.sampled_from(
    ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1e308", "-0.0"]
)
JSON_LEAF = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 60),
    HUGE,
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(string.printable, max_size=12),
)
JSON_VALUE = st.recursive(
    JSON_LEAF,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=8,
)


def json_text(value) -> str:
    return json.dumps(value, allow_nan=True)


def set_value():
    """Text after ``KEY=``: JSON of any type, special floats, or bare words."""
    return st.one_of(
        JSON_VALUE.map(json_text),
        SPECIAL_FLOATS,
        st.text(string.ascii_letters + string.digits + "[]{},.:-_ ", max_size=12),
    )


RANDOM_AREAS_KEYS = [
    "rows", "cols", "k", "seed", "grid", "model", "p_max", "origin", "target", "n_uavs",
    "walls", "cell_size", "texture",
]  # fmt: skip
SET_KEY = st.one_of(
    st.sampled_from(RANDOM_AREAS_KEYS),
    st.from_regex(r"[a-z][a-z_]{0,8}", fullmatch=True),  # unknown keys (mostly)
)


# small maps: a valid value must run in well under LIMIT, so counts stay modest here and
# "huge" means beyond 64 bits (refused, not run)
SMALL_MAP = ["--set", "rows=7", "--set", "cols=7", "--set", "k=2"]


def flag_value():
    """Option text: numbers of every kind, NaN/inf, words, empty."""
    return st.one_of(
        st.integers(-10, 10).map(str),
        HUGE.map(str),
        SPECIAL_FLOATS,
        st.sampled_from(
            ["nan", "inf", "-inf", "", " ", "1.5", "-0.5", "1e3", "0x10", "1_000", "٣"]
        ),
        st.text(string.printable, max_size=8),
    )


# --------------------------------------------------------------------- --set values
@SETTINGS
@given(key=SET_KEY, value=set_value(), command=st.sampled_from(["plan", "compare"]))
def test_cli_properties__set_values(capsys, key, value, command):
    out = example_dir() / "o"
    argv = [command, "--scenario", "random-areas", *SMALL_MAP, "--set", f"{key}={value}"]
    if command == "compare":
        argv += ["--n-uavs", "2", "--episodes", "20", "--strategies", "same", "--no-progress"]
    code = run(capsys, f"set:{command}", argv + ["--out", out], [key, "--set"], out)
    if code == 0:
        assert (out / ("plan.json" if command == "plan" else "compare.json")).is_file()


# ----------------------------------------------------------------------- flag values
FLAGS = {
    "plan": (["plan", "--scenario", "tiny"], ["--c", "--n-uavs", "--penalty", "--r-min",
             "--seed", "--method"]),
    "compare": (["compare", "--scenario", "tiny", "--n-uavs", "2", "--episodes", "10",
                 "--strategies", "same", "--no-progress"],
                ["--c", "--k", "--mc-seed", "--chunk-size", "--model", "--seed"]),
    "sweep": (["sweep", "--local", "--quiet", "--no-figure"], ["--retries", "--workers",
              "--chunk-size", "--connect-timeout"]),
    "evaluate": (["evaluate", "--model", "nowhere/model.zip"], ["--episodes", "--seed"]),
    "benchmark-rl": (["benchmark-rl", "--model", "nowhere"], ["--episodes", "--batches",
                     "--seed", "--eval-seeds"]),
}  # fmt: skip
# flags whose large valid values ask for long work: generated only where they are invalid
COSTLY = {"--n-uavs", "--episodes", "--batches", "--workers"}


@SETTINGS
@given(data=st.data(), command=st.sampled_from(sorted(FLAGS)))
def test_cli_properties__flag_values(capsys, data, command, tmp_path_factory):
    base, flags = FLAGS[command]
    flag = data.draw(st.sampled_from(flags), label="flag")
    value = data.draw(flag_value(), label="value")
    if flag in COSTLY:
        try:
            if int(value) > 4:
                value = str(-int(value))
        except ValueError:
            pass
    out = example_dir() / "o"
    argv = [*base, f"{flag}={value}", "--out", out]
    if command == "sweep":
        cfg = out.parent / "c.json"
        cfg.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": 1, "strategies": ["same"],
                                   "episodes": 5, "retries": 0}))  # fmt: skip
        argv += ["--config", cfg]
    names = [flag, "--out" if command != "sweep" else flag]
    if command in ("evaluate", "benchmark-rl"):
        names.append("--model")  # a valid value reaches the (missing) model
    run(capsys, f"flag:{command}", argv, names, out)


def runs_the_demo(text: str) -> bool:
    try:
        return int(text) >= 0  # int() also takes "1_000", " 7 ", "٣"
    except ValueError:
        return False


@settings(SETTINGS, max_examples=max(1, EXAMPLES // 2))
@given(seed=st.one_of(st.integers(max_value=-1).map(str), flag_value().filter(lambda v: not runs_the_demo(v))))  # fmt: skip
def test_cli_properties__demo_seed(capsys, seed):
    out = example_dir() / "o"
    code = run(capsys, "flag:demo", ["demo", f"--seed={seed}", "--out", out], ["--seed"], out)
    assert code == 2  # only invalid seeds are generated (a valid one runs the whole demo)


# ------------------------------------------------------------ scenario names and paths
def scenario_argument(tmp: pathlib.Path):
    def make(kind: str, name: str) -> str:
        if kind == "name":
            return name
        path = tmp / (name or "x")
        if kind == "missing.npz":
            return str(path.with_suffix(".npz"))
        if kind == "dir.npz":
            path.with_suffix(".npz").mkdir(exist_ok=True)
            return str(path.with_suffix(".npz"))
        if kind == "garbage.npz":
            path.with_suffix(".npz").write_bytes(name.encode() * 3)
            return str(path.with_suffix(".npz"))
        path.with_suffix(".txt").write_text(name)  # a file that is not a scenario
        return str(path.with_suffix(".txt"))

    names = st.text(string.ascii_letters + string.digits + "-_.", min_size=1, max_size=10)
    kinds = st.sampled_from(["name", "missing.npz", "dir.npz", "garbage.npz", "text"])
    return st.builds(make, kinds, names)


@SETTINGS
@given(data=st.data(), command=st.sampled_from(["plan", "compare"]))
def test_cli_properties__scenario_names_and_paths(capsys, data, command):
    tmp = example_dir()
    scenario = data.draw(scenario_argument(tmp), label="scenario")
    out = tmp / "o"
    argv = [command, "--scenario", scenario, "--out", out]
    if command == "compare":
        argv += ["--episodes", "0", "--strategies", "same", "--n-uavs", "1"]
    names = ["--scenario", "scenario", os.path.basename(scenario)]
    run(capsys, f"scenario:{command}", argv, names, out)


@SETTINGS
@given(kind=st.sampled_from(["file", "under-file", "deep-name", "long-name", "nul"]))
def test_cli_properties__bad_out_paths(capsys, kind):
    tmp = example_dir()
    (tmp / "f").write_text("x")
    out = {
        "file": tmp / "f",
        "under-file": tmp / "f" / "sub",
        "deep-name": tmp / ("d" * 300),
        "long-name": tmp / "/".join(["x" * 250] * 20),
        "nul": str(tmp / "a") + "\x00b",
    }[kind]
    argv = ["plan", "--scenario", "tiny", "--out", out]
    names = ["--out", "null byte"]
    run(capsys, "out-path", argv, names)
    assert (tmp / "f").read_text() == "x"


# ------------------------------------------------------------------ sweep config reader
def fake_cell(cell):
    """Stand-in for run_cell: a finished record at once (the reader is under test)."""
    return {"cell_id": cell.cell_id, "index": cell.index, **cell.spec(), "status": "ok",
            "note": "", "exact": None, "monte_carlo": None}  # fmt: skip


@pytest.fixture
def fast_cells(monkeypatch):
    monkeypatch.setattr(sweep_runners, "run_cell", fake_cell)


SCENARIO_ENTRY = st.one_of(
    st.sampled_from(["tiny", "paper", "random-areas", "barrier", "atlantis", "x.npz"]),
    st.fixed_dictionaries(
        {"name": st.sampled_from(["random-areas", "tiny", "nope"])},
        optional={
            "seeds": st.one_of(JSON_VALUE, st.lists(st.integers(-2, 3), max_size=3)),
            "params": st.one_of(
                JSON_VALUE,
                st.dictionaries(
                    st.sampled_from(RANDOM_AREAS_KEYS[:4] + ["walls", "origin", "zz"]),
                    JSON_VALUE,
                    max_size=3,
                ),
            ),  # fmt: skip
            "bogus": JSON_VALUE,
        },
    ),
    JSON_VALUE,
)
CONFIG_VALUE = {
    "scenarios": st.one_of(st.lists(SCENARIO_ENTRY, max_size=3), SCENARIO_ENTRY),
    "strategies": st.one_of(st.lists(st.sampled_from(["same", "disjoint", "warp"]), max_size=3), JSON_VALUE),
    "n_uavs": st.one_of(st.lists(st.integers(-1, 3), max_size=3), JSON_VALUE),
    "k": st.one_of(st.lists(st.integers(-1, 4), max_size=3), JSON_VALUE),
    "models": st.one_of(st.lists(st.sampled_from(["latent", "independent", "gaussian"]), max_size=2), JSON_VALUE),
    "episodes": st.one_of(st.integers(-3, 50), JSON_VALUE),
    "c": st.one_of(st.floats(allow_nan=True), JSON_VALUE),
    "seed": JSON_VALUE,
    "chunk_size": JSON_VALUE,
    "retries": st.one_of(st.integers(-1, 2), JSON_VALUE),
}  # fmt: skip
CONFIG = st.one_of(
    st.fixed_dictionaries({}, optional={**CONFIG_VALUE, "junk": JSON_VALUE}),
    JSON_VALUE,  # not a mapping at all, mostly
)


def config_names() -> list[str]:
    return ["--config", *CONFIG_KEYS, "scenario", "config"]


@SETTINGS
@given(config=CONFIG)
def test_cli_properties__sweep_config_structures(capsys, fast_cells, config):
    tmp = example_dir()
    path = tmp / "sweep.json"
    path.write_text(json_text(config))
    out = tmp / "o"
    argv = ["sweep", "--config", path, "--local", "--quiet", "--no-figure", "--out", out]
    code = run(capsys, "config:structure", argv, config_names(), out)
    if code == 0:
        rows = list(csv.DictReader((out / "sweep.csv").open()))
        assert rows and len(rows) == len((out / "cells.jsonl").read_text().splitlines())


VALID_CONFIG = {"scenarios": ["tiny"], "n_uavs": [1, 2], "k": 1, "strategies": ["same"],
                "episodes": 5, "retries": 0}  # fmt: skip


@SETTINGS
@given(key=st.sampled_from(CONFIG_KEYS), value=JSON_VALUE)
def test_cli_properties__sweep_config_one_bad_key(capsys, fast_cells, key, value):
    tmp = example_dir()
    path = tmp / "sweep.json"
    path.write_text(json_text({**VALID_CONFIG, key: value}))
    out = tmp / "o"
    argv = ["sweep", "--config", path, "--local", "--quiet", "--no-figure", "--out", out]
    names = [repr(key), f"{key}[", f"{key}=", "scenario", "no cells"]
    code = run(capsys, "config:one-key", argv, names, out)
    if code == 0:
        assert (out / "sweep.csv").is_file() and (out / "cells.jsonl").is_file()


@SETTINGS
@given(
    kind=st.sampled_from(["deep-list", "deep-dict", "deep-params", "bad-utf8", "bytes", "bigint"]),
    depth=st.integers(50, 60000),
    junk=st.binary(min_size=1, max_size=40),
)
def test_cli_properties__sweep_config_bytes(capsys, fast_cells, kind, depth, junk):
    tmp = example_dir()
    path = tmp / "sweep.json"
    body = {
        "deep-list": b'{"scenarios": ' + b"[" * depth + b"]" * depth + b"}",
        "deep-dict": b'{"scenarios": ' + b'{"a":' * depth + b"1" + b"}" * depth + b"}",
        "deep-params": b'{"scenarios": [{"name": "random-areas", "params": {"rows": '
        + b"[" * depth
        + b"]" * depth
        + b"}}]}",
        "bad-utf8": b'{"scenarios": ["tiny\xff' + junk + b'"]}',
        "bytes": junk,
        "bigint": b'{"scenarios": ["tiny"], "seed": ' + b"7" * (depth % 9000 + 10) + b"}",
    }[kind]
    path.write_bytes(body)
    out = tmp / "o"
    argv = ["sweep", "--config", path, "--local", "--quiet", "--no-figure", "--out", out]
    run(capsys, f"config:{kind}", argv, config_names(), out)


RECORD_LINE = st.one_of(
    JSON_VALUE.map(lambda v: json_text(v).encode()),
    st.dictionaries(
        st.sampled_from(["cell_id", "status", "strategy", "k", "monte_carlo"]),
        JSON_VALUE,
        max_size=4,
    ).map(lambda v: json_text(v).encode()),  # fmt: skip
    st.binary(max_size=30).filter(lambda b: b"\n" not in b),
)


@SETTINGS
@given(lines=st.lists(RECORD_LINE, min_size=1, max_size=3), torn=st.booleans())
def test_cli_properties__corrupt_records(capsys, fast_cells, lines, torn):
    tmp = example_dir()
    path = tmp / "sweep.json"
    path.write_text(json.dumps({"scenarios": ["tiny"], "n_uavs": 1, "strategies": ["same"]}))
    out = tmp / "o"
    out.mkdir()
    raw = b"\n".join(lines) + (b"" if torn else b"\n")
    (out / "cells.jsonl").write_bytes(raw)
    argv = ["sweep", "--config", path, "--local", "--quiet", "--no-figure", "--out", out]
    code = run(capsys, "records", argv, ["cells.jsonl"])
    after = (out / "cells.jsonl").read_bytes()
    if code == 2:
        assert after == raw  # refused: the file is left as it was, for the user to mend
    else:
        assert_complete(out)
        assert after.endswith(b"\n")


# ------------------------------------------------------------- training-run configs
TRAIN_CONFIG = st.fixed_dictionaries(
    {},
    optional={
        "format": st.just("uavthreat-train-config"),
        "version": st.just(1),
        "algo": st.one_of(st.just("ppo"), JSON_VALUE),
        "scenario": st.one_of(st.sampled_from(["tiny", "random-areas", "nope"]), JSON_VALUE),
        "scenario_kwargs": st.one_of(st.dictionaries(st.sampled_from(["rows", "origin", "walls"]),
                                                     JSON_VALUE, max_size=2), JSON_VALUE),
        "n_uavs": st.one_of(st.integers(-1, 3), JSON_VALUE),
        "observation": st.one_of(st.just("local"), JSON_VALUE),
    },
)  # fmt: skip


@settings(SETTINGS, max_examples=max(1, 2 * EXAMPLES // 3))
@given(config=st.one_of(TRAIN_CONFIG, JSON_VALUE), command=st.sampled_from(["evaluate", "benchmark-rl"]))  # fmt: skip
def test_cli_properties__training_run_configs(capsys, config, command):
    tmp = example_dir()
    run_dir = tmp / "run"
    run_dir.mkdir()
    (run_dir / "model.zip").write_bytes(b"PK\x03\x04 not a model")
    (run_dir / "config.json").write_text(json_text(config))
    out = tmp / "o"
    argv = [command, "--model", run_dir, "--episodes", "2"]
    if command == "benchmark-rl":
        argv += ["--out", out]
    code = run(capsys, f"train-config:{command}", argv, [str(run_dir), "model", "config"], out)
    assert code == 2  # never a model: refused, whatever the config says
    if command == "benchmark-rl":
        assert not out.exists() or not any(out.iterdir())


def test_cli_properties__special_floats_are_refused_as_numbers(capsys):
    # a fixed check of the generator's NaN/inf spellings against every float option of plan
    for flag in ("--c", "--penalty", "--r-min"):
        for value in ("nan", "NaN", "inf", "-inf", "1e999"):
            out = example_dir() / "o"
            code = run(capsys, "flag:plan", ["plan", "--scenario", "tiny", flag, value, "--out", out], [flag])  # fmt: skip
            assert code == 2 and not out.exists()
    assert math.isnan(float("nan"))
