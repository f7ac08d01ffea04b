"""Tampered scenario files: each is refused with ScenarioFileError naming the member, in bounded
memory and time (the loader checks sizes and ``.npy`` headers before it decompresses anything),
and writers leave no partial or temporary file behind when a write fails."""

from __future__ import annotations

import collections
import io
import json
import os
import time
import tracemalloc
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env.atomic import atomic_write, write_text_atomic
from uavthreat_env.scenarios import (
    ScenarioFileError,
    load_scenario,
    random_areas,
    save_scenario,
    tiny,
)
from uavthreat_env.scenarios import files as scenario_files

from .bad_inputs_cases import COUNTS, summary
from .scenario_cases import scenarios_equal

MB = 2**20


def npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


def npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    """The bytes of a version 1.0 ``.npy`` header declaring ``shape`` and ``descr``."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": shape}
    )
    return buf.getvalue()


def members_of(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as zf:
        return {i.filename: zf.read(i) for i in zf.infolist()}


def write_members(path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def with_header(members: dict[str, bytes], **changes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(_zip(members))) as zf, zf.open("header.npy") as fh:
        header = json.loads(str(np.lib.format.read_array(fh)))
    header.update(changes)
    return {**members, "header.npy": npy_bytes(np.array(json.dumps(header)))}


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "good.npz"
    save_scenario(tiny(), path)  # 5 x 7 = 35 cells
    return path


def refused(path, member: str, match: str | None = None) -> ScenarioFileError:
    """Load ``path``; assert a ScenarioFileError naming ``member`` in < 2 s and < 50 MB."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(ScenarioFileError, match=match) as err:
            load_scenario(path)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    elapsed = time.perf_counter() - t0
    assert member in str(err.value), str(err.value)
    assert str(path) in str(err.value)
    assert peak < 50 * MB, f"peak traced memory {peak / MB:.0f} MB"
    assert elapsed < 2.0, f"{elapsed:.2f} s"
    return err.value


# ------------------------------------------------------------------- tampered members
def test_bad_files__huge_declared_shape_is_refused_before_allocating(tmp_path, good):
    m = members_of(good)
    # 10**12 float64 would be 8 TB: the header alone must be enough to refuse it
    m["risk0_p_occupied.npy"] = npy_header((10**12,)) + bytes(8 * 35)
    path = tmp_path / "huge.npz"
    write_members(path, m)
    refused(path, "risk0_p_occupied", r"shape \(1000000000000,\), expected \(35,\)")


def test_bad_files__huge_declared_grid_is_refused(tmp_path, good):
    m = with_header(
        members_of(good),
        grid={"kind": "square", "rows": 10**6, "cols": 10**6, "connectivity": 8, "cell_size": 1.0},
    )
    path = tmp_path / "huge_grid.npz"
    write_members(path, m)
    refused(path, "grid", "above (max_cells|MAX_CELLS)")


@pytest.mark.parametrize(
    ("arr", "match"),
    [
        (np.ones(35, dtype=np.int64), "dtype int64"),
        (np.ones(35, dtype=np.complex128), "dtype complex128"),
        (np.ones(35, dtype=bool), "dtype bool"),
        (np.array(["0.5"] * 35), "dtype <U3"),
        (np.array([0.5] * 35, dtype=object), "Python objects"),
        (np.zeros(35, dtype=[("a", "<f8")]), "dtype"),
    ],
)
def test_bad_files__wrong_dtypes_are_refused(tmp_path, good, arr, match):
    m = members_of(good)
    m["risk0_p_detect_given_clear.npy"] = npy_bytes(arr)
    path = tmp_path / "dtype.npz"
    write_members(path, m)
    refused(path, "risk0_p_detect_given_clear", match)


def test_bad_files__object_header_is_never_unpickled(tmp_path, good, monkeypatch):
    import pickle

    def no_pickle(*args, **kwargs):
        raise AssertionError("the loader unpickled something")

    m = members_of(good)
    m["header.npy"] = npy_bytes(np.array([{"format": "uavthreat-scenario"}], dtype=object))
    path = tmp_path / "pickle.npz"
    write_members(path, m)
    monkeypatch.setattr(pickle, "loads", no_pickle)
    monkeypatch.setattr(pickle, "load", no_pickle)
    refused(path, "header", "Python objects")


@pytest.mark.parametrize("keep", [0, 60, 128, 200])
def test_bad_files__truncated_member_is_refused(tmp_path, good, keep):
    m = members_of(good)
    m["risk0_p_kill_given_detect.npy"] = m["risk0_p_kill_given_detect.npy"][:keep]
    path = tmp_path / "truncated.npz"
    write_members(path, m)
    refused(path, "risk0_p_kill_given_detect")


def test_bad_files__member_with_a_wrong_crc_is_refused(tmp_path, good):
    m = members_of(good)
    path = tmp_path / "crc.npz"
    write_members(path, m)
    raw = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("risk0_p_occupied.npy")
    # patch the CRC of that member in its local header and in the central directory
    crc = info.CRC.to_bytes(4, "little")
    assert raw.count(crc) == 2
    raw = raw.replace(crc, (info.CRC ^ 1).to_bytes(4, "little"))
    path.write_bytes(bytes(raw))
    refused(path, "risk0_p_occupied", "corrupt")


def test_bad_files__broken_deflate_stream_names_the_member(tmp_path, good):
    m = members_of(good)
    m["risk0_p_occupied.npy"] = npy_bytes(np.linspace(0, 1, 35))  # not all zeros: real deflate
    path = tmp_path / "deflate.npz"
    write_members(path, m)
    raw = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("risk0_p_occupied.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for i in range(start, start + info.compress_size):  # garble the compressed data
        raw[i] = 0xFF
    path.write_bytes(bytes(raw))
    refused(path, "risk0_p_occupied", "corrupt")


def test_bad_files__decompression_bomb_is_refused_without_inflating(tmp_path, good):
    # 1 GB of zeros declared by a ~1 MB member of a 35-cell scenario
    m = members_of(good)
    path = tmp_path / "bomb.npz"
    n = 125_000_000
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in m.items():
            if name != "risk0_p_occupied.npy":
                zf.writestr(name, data)
        with zf.open("risk0_p_occupied.npy", "w", force_zip64=True) as fh:
            fh.write(npy_header((n,)))
            chunk = bytes(8 * 2**20)
            for _ in range(8 * n // len(chunk)):
                fh.write(chunk)
            fh.write(bytes(8 * n % len(chunk)))
    assert path.stat().st_size < 2 * MB
    refused(path, "risk0_p_occupied", "declares")


def test_bad_files__bomb_consistent_with_a_huge_declared_grid_is_refused(tmp_path, good):
    m = members_of(good)
    n = 125_000_000  # 11180 x 11181 cells, 1 GB per array
    m = with_header(
        m, grid={"kind": "square", "rows": 11180, "cols": 11181, "connectivity": 8, "cell_size": 1}
    )
    m["risk0_p_occupied.npy"] = npy_header((n,))  # the data would follow
    path = tmp_path / "bomb_grid.npz"
    write_members(path, m)
    refused(path, "grid", "above (max_cells|MAX_CELLS)")


def test_bad_files__forged_compression_ratio_is_refused(tmp_path, good):
    write_members(tmp_path / "x.npz", members_of(good))
    raw = bytearray((tmp_path / "x.npz").read_bytes())
    with zipfile.ZipFile(tmp_path / "x.npz") as zf:
        info = zf.getinfo("risk0_p_occupied.npy")
    # claim 2**31 uncompressed bytes in the central directory entry of that member
    # (46 fixed bytes precede the name; the uncompressed size is at offset 24)
    pos = raw.find(b"risk0_p_occupied.npy", raw.find(b"PK\x01\x02")) - 46
    assert raw[pos : pos + 4] == b"PK\x01\x02"
    raw[pos + 24 : pos + 28] = (2**31).to_bytes(4, "little")
    path = tmp_path / "ratio.npz"
    path.write_bytes(bytes(raw))
    assert info.compress_size * 1100 < 2**31
    refused(path, "risk0_p_occupied", "ratio above")


def test_bad_files__huge_header_member_is_refused(tmp_path, good):
    m = members_of(good)
    m["header.npy"] = npy_header((), "<U100000000")  # a 400 MB string would follow
    path = tmp_path / "header.npz"
    write_members(path, m)
    refused(path, "header", "corrupt")
    # and one whose zip entry declares it: refused by size before reading
    path2 = tmp_path / "header2.npz"
    with zipfile.ZipFile(path2, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in m.items():
            if name != "header.npy":
                zf.writestr(name, data)
        with zf.open("header.npy", "w", force_zip64=True) as fh:
            fh.write(npy_header((), "<U5000000"))
            fh.write(bytes(20_000_000))
    refused(path2, "header", "MAX_HEADER_BYTES")


def test_bad_files__wrong_grid_size_names_the_array(tmp_path, good):
    m = with_header(
        members_of(good),
        grid={"kind": "square", "rows": 6, "cols": 7, "connectivity": 8, "cell_size": 1.0},
    )
    path = tmp_path / "grid.npz"
    write_members(path, m)
    refused(path, "risk0_p_occupied", r"shape \(35,\), expected \(42,\)")


def test_bad_files__missing_and_extra_members(tmp_path, good):
    m = members_of(good)
    missing = {k: v for k, v in m.items() if k != "risk0_p_detect_given_threat.npy"}
    write_members(tmp_path / "missing.npz", missing)
    refused(tmp_path / "missing.npz", "risk0_p_detect_given_threat", "missing")
    write_members(tmp_path / "extra.npz", {**m, "evil.npy": npy_bytes(np.zeros(3))})
    refused(tmp_path / "extra.npz", "evil.npy", "not part of the format")
    write_members(tmp_path / "txt.npz", {**m, "notes.txt": b"hello"})
    refused(tmp_path / "txt.npz", "notes.txt", "not a .npy array")
    write_members(
        tmp_path / "extra_map.npz", {**m, "risk1_p_occupied.npy": m["risk0_p_occupied.npy"]}
    )
    refused(tmp_path / "extra_map.npz", "risk1_p_occupied", "not part of the format")
    # n_maps far beyond the members: found missing at once, not after 10**9 iterations
    write_members(tmp_path / "n_maps.npz", with_header(m, n_maps=10**9))
    refused(tmp_path / "n_maps.npz", "risk1_p_occupied", "missing")


def test_bad_files__compression_method_other_than_deflate_is_refused(tmp_path, good):
    m = members_of(good)
    path = tmp_path / "lzma.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_LZMA) as zf:
        for name, data in m.items():
            zf.writestr(name, data)
    refused(path, "header.npy", "compression method")


@pytest.mark.parametrize(
    "content", [b"", b"not a zip file at all", b"PK\x03\x04" + bytes(100), bytes(5000)]
)
def test_bad_files__not_a_zip(tmp_path, content):
    path = tmp_path / "junk.npz"
    path.write_bytes(content)
    with pytest.raises(ScenarioFileError, match="corrupt or not an npz"):
        load_scenario(path)


@pytest.mark.parametrize(
    "header_text",
    ["[" * 100_000, '{"n_maps": ' + "9" * 5000 + "}", "\ud800", "NaN"],
)
def test_bad_files__hostile_json_headers(tmp_path, good, header_text):
    m = members_of(good)
    m["header.npy"] = npy_bytes(np.array(header_text))
    path = tmp_path / "json.npz"
    write_members(path, m)
    refused(path, "header")


def test_bad_files__max_cells_argument(tmp_path, good):
    with pytest.raises(ScenarioFileError, match="above max_cells=20"):
        load_scenario(good, max_cells=20)
    assert scenarios_equal(load_scenario(good, max_cells=35), tiny())
    for bad in (0, 1.5, "big", None, True):
        with pytest.raises(ValueError, match="max_cells"):
            load_scenario(good, max_cells=bad)


def test_bad_files__valid_big_file_loads_in_memory_proportional_to_its_arrays(tmp_path):
    sc = random_areas(300, 300, k=5, seed=1)
    path = tmp_path / "big.npz"
    save_scenario(sc, path)
    tracemalloc.start()
    back = load_scenario(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert scenarios_equal(back, sc)
    # four arrays of 90k float64 (2.9 MB) read once, validated into the RiskMap (a copy each)
    assert peak < 12 * MB, peak / MB


# ---------------------------------------------------------- random corruption (fuzzing)
_FUZZ_BASE: dict[str, bytes] = {}


def _base_bytes() -> bytes:
    """The bytes of ``tiny()`` saved once (hypothesis reuses them for every example)."""
    if not _FUZZ_BASE:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            p = os.path.join(tmp, "f.npz")
            save_scenario(tiny(), p)
            with open(p, "rb") as fh:
                _FUZZ_BASE["b"] = fh.read()
    return _FUZZ_BASE["b"]


@settings(
    max_examples=examples(150),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    kind=st.sampled_from(["flip", "truncate", "insert", "zero_run"]),
    pos=st.floats(0, 1, allow_nan=False),
    value=st.integers(0, 255),
    length=st.integers(1, 64),
)
def test_bad_files__random_corruption_is_refused_or_loads_intact(
    tmp_path, kind, pos, value, length
):
    raw = bytearray(_base_bytes())
    i = int(pos * (len(raw) - 1))
    if kind == "flip":
        raw[i] ^= value or 1
    elif kind == "truncate":
        raw = raw[:i]
    elif kind == "insert":
        raw[i:i] = bytes([value]) * length
    else:
        raw[i : i + length] = bytes(len(raw[i : i + length]))
    path = tmp_path / "fuzz.npz"
    path.write_bytes(bytes(raw))
    try:
        back = load_scenario(path)
    except ScenarioFileError:
        COUNTS[("load_scenario (corrupted bytes)", kind, "refused")] += 1
        return
    COUNTS[("load_scenario (corrupted bytes)", kind, "accepted")] += 1
    # the CRC of every member is checked: a file that loads holds the saved scenario
    assert scenarios_equal(back, tiny())


def test_bad_files__every_single_bit_flip_is_refused_or_loads_intact(tmp_path):
    """Every bit of a saved file flipped in turn: local headers (flags, version, sizes), the
    deflate streams and the central directory. Each result is a ScenarioFileError or the
    saved scenario itself, never another exception."""
    raw0 = bytes(_base_bytes())
    path = tmp_path / "flip.npz"
    outcomes = collections.Counter()
    for i in range(len(raw0)):
        for bit in range(8):
            raw = bytearray(raw0)
            raw[i] ^= 1 << bit
            path.write_bytes(bytes(raw))
            try:
                back = load_scenario(path)
            except ScenarioFileError:
                outcomes["refused"] += 1
                continue
            assert scenarios_equal(back, tiny()), f"byte {i} bit {bit} loaded a different scenario"
            outcomes["accepted"] += 1
    COUNTS[("load_scenario (every bit flipped)", "flip", "refused")] += outcomes["refused"]
    COUNTS[("load_scenario (every bit flipped)", "flip", "accepted")] += outcomes["accepted"]
    # about three in four flips hit a checked byte (CRC-covered data, sizes, names, flags)
    assert outcomes["refused"] > 0.6 * 8 * len(raw0)


# ------------------------------------------------------------------------ atomic writes
class Boom(RuntimeError):
    pass


def _listing(d) -> list[str]:
    return sorted(os.listdir(d))


@pytest.mark.parametrize("after_bytes", [0, 1, 100, 1000])
def test_atomic__save_scenario_failing_mid_write_leaves_nothing(tmp_path, monkeypatch, after_bytes):
    """A failure inside the write (after some bytes reached the temporary file) leaves no
    file and no temporary file; an existing file is kept unchanged."""
    real_open = os.fdopen
    written = [0]

    class FailingFile:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            if written[0] + len(data) > after_bytes:
                keep = max(after_bytes - written[0], 0)
                self.fh.write(bytes(data)[:keep])
                raise Boom("disk full mid-write")
            written[0] += len(data)
            return self.fh.write(data)

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.fh.__exit__(*exc)

    def failing_fdopen(*args, **kwargs):
        return FailingFile(real_open(*args, **kwargs))

    sc = random_areas(20, 20, k=3, seed=0)
    monkeypatch.setattr(scenario_files.os, "fdopen", failing_fdopen, raising=True)
    with pytest.raises(Boom):
        save_scenario(sc, tmp_path / "new.npz")
    assert _listing(tmp_path) == []
    monkeypatch.undo()
    save_scenario(tiny(), tmp_path / "old.npz")
    before = (tmp_path / "old.npz").read_bytes()
    monkeypatch.setattr(scenario_files.os, "fdopen", failing_fdopen, raising=True)
    written[0] = 0
    with pytest.raises(Boom):
        save_scenario(sc, tmp_path / "old.npz")
    assert _listing(tmp_path) == ["old.npz"]
    assert (tmp_path / "old.npz").read_bytes() == before


@pytest.mark.parametrize("stage", ["write", "fsync", "replace", "chmod"])
def test_atomic__write_failing_at_each_stage_leaves_nothing(tmp_path, monkeypatch, stage):
    import uavthreat_env.atomic as atomic

    def boom(*args, **kwargs):
        raise Boom(stage)

    if stage == "write":

        def writer(fh):
            fh.write("partial")
            raise Boom(stage)
    else:
        monkeypatch.setattr(atomic.os, stage, boom)

        def writer(fh):
            fh.write("complete")

    with pytest.raises(Boom):
        with atomic_write(tmp_path / "out.txt", "w") as fh:
            writer(fh)
    assert _listing(tmp_path) == []
    with pytest.raises(Boom):
        if stage == "write":
            with atomic_write(tmp_path / "out.txt", "w") as fh:
                writer(fh)
        else:
            write_text_atomic(tmp_path / "out.txt", "x")
    assert _listing(tmp_path) == []


def test_atomic__keyboard_interrupt_mid_save_leaves_nothing(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_scenario(tiny(), tmp_path / "s.npz")
    assert _listing(tmp_path) == []


def test_atomic__save_into_missing_directory_or_onto_a_directory_is_refused(tmp_path):
    with pytest.raises(ValueError, match="path=.*not a directory: create it first"):
        save_scenario(tiny(), tmp_path / "no" / "such" / "dir.npz")
    (tmp_path / "d").mkdir()
    with pytest.raises(ValueError, match="path=.*is a directory"):
        save_scenario(tiny(), tmp_path / "d")
    with pytest.raises(ValueError, match="path=.*is a directory"):
        write_text_atomic(str(tmp_path) + os.sep, "x")
    assert _listing(tmp_path) == ["d"] and _listing(tmp_path / "d") == []


def test_atomic__the_longest_legal_file_name_saves(tmp_path):
    """A 255-byte file name (the usual file-system limit) saves: the temporary file beside it
    takes a short name of its own (it was the whole name with a prefix and a suffix)."""
    name = "m" * 251 + ".npz"
    save_scenario(tiny(), tmp_path / name)
    assert _listing(tmp_path) == [name]
    write_text_atomic(tmp_path / ("t" * 255), "x")
    assert (tmp_path / ("t" * 255)).read_text() == "x"


# ------------------------------------------------------------------------------ counts
def test_bad_inputs__zz_counts():  # last test of the bad-input modules (they run in order)
    """Print what the suite tried (run with -s to see it); the counts go into the report."""
    print("\n" + summary())
    path = os.environ.get("UAVTHREAT_BAD_INPUT_COUNTS")
    if path:
        with open(path, "w") as fh:
            fh.write(summary() + "\n")
    assert COUNTS  # the suite ran


# ------------------------------------------------------------------- header values, second round
@pytest.mark.parametrize(
    "changes, match",
    [
        ({"version": True}, "version True"),  # True == 1 in Python: refused as not an int
        ({"version": 1.0}, "version 1.0"),
        ({"colour": "red"}, "unknown key"),  # a key save_scenario never writes
        ({"time_limit": 10**30}, "time_limit"),  # once a numba TypingError at reset
        ({"n_uavs": 10**30}, "n_uavs"),
        ({"name": "\x1b[2J\x1b[H"}, "control characters"),  # would clear the terminal of `plan`
        ({"name": "x" * 100_000}, "characters"),
    ],
)
def test_bad_files__header_values_are_refused(tmp_path, good, changes, match):
    path = tmp_path / "tampered.npz"
    write_members(path, with_header(members_of(good), **changes))
    with pytest.raises(ScenarioFileError, match=match) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_bad_files__an_event_step_out_of_reach_is_refused(tmp_path, good):
    path = tmp_path / "event.npz"
    event = {"step": 10**30, "uav": 0, "cell": None, "risk": 0}  # once an OverflowError in the env
    write_members(path, with_header(members_of(good), events=[event]))
    with pytest.raises(ScenarioFileError, match="MapEvent step"):
        load_scenario(path)
