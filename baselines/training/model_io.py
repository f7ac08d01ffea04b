"""The SB3 models of a training run: built from its config, saved with a record, read back safely.

stable-baselines3 keeps a model's settings in the ``data`` member of ``model.zip``, and some of
them (``":serialized:"`` entries) are cloudpickle that ``PPO.load`` unpickles: a foreign file
would run its own code. Nothing here unpickles. :func:`load_model` reads the zip with
``zipfile`` (a regular file of bounded size, a small central directory, no zip64 tricks, no
member paths), loads ``policy.pth`` (and ``policy.optimizer.pth`` to resume) with
``torch.load(..., weights_only=True)``, never reads ``data``, rebuilds the model with
:func:`make_model` from the run's validated ``config.json`` and loads the weights with
``strict=True``: a file that needs more, or holds another network, is refused with a
:class:`ModelFileError` naming it.

Every model the trainer writes gets a **record** beside it (``model.zip`` -> ``model.json``,
``model_<n>_steps.zip`` -> ``model_<n>_steps.json``), written atomically just before the model:
its step count, the sha256 of the zip and of the run's config, and whether it is the final
model. A checkpoint's step count comes from its record, never from its file name, and a
record that does not match its zip (or the run) leaves the zip unused (:func:`read_record`).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
import zipfile
from pathlib import Path as FilePath
from typing import Any

from baselines.files import read_regular_file as read_file
from baselines.training.learners import policy_spec
from baselines.training.sim_options import short
from baselines.training.train_config import (
    CONFIG_NAME,
    IMITATION_DEFAULTS,
    MODEL_NAME,
    TrainConfig,
    algo_class,
    read_config_json,
)
from baselines.training.vec_env import UAVVecEnv, UAVVecMonitor
from uavthreat_env.atomic import atomic_write, write_json

__all__ = [
    "ModelFileError",
    "MAX_MODEL_BYTES",
    "RECORD_FORMAT",
    "make_vec_env",
    "make_model",
    "save_model",
    "record_path",
    "config_digest",
    "read_regular_file",
    "read_weights",
    "read_record",
    "load_weights",
    "load_model",
    "run_config",
]

#: Largest model file read [bytes] (the networks of this project take a few MB).
MAX_MODEL_BYTES = 1 << 30
#: Largest central directory of a model zip [bytes] (SB3 writes six members, < 1 kB).
MAX_DIRECTORY_BYTES = 1 << 16
MAX_RECORD_BYTES = 1 << 16
RECORD_FORMAT = "uavthreat-model-record"
#: The members read: the policy's weights, and its optimizer's state to resume training.
POLICY_MEMBER = "policy.pth"
OPTIMIZER_MEMBER = "policy.optimizer.pth"


class ModelFileError(ValueError):
    """A model file that cannot be used: its message names the file and what is wrong."""


def make_vec_env(config: TrainConfig, seed: int | None = None) -> UAVVecMonitor:
    """The training env: :class:`UAVVecMonitor` over :class:`UAVVecEnv` for ``config``
    (its SimConfig with the learner's discount, :meth:`TrainConfig.train_sim`)."""
    venv = UAVVecEnv(
        config.scenario,
        n_episodes=config.n_episodes,
        config=config.train_sim(),
        map_seeds=config.train_seeds,
        scenario_kwargs=config.scenario_kwargs,
        seed=config.seed if seed is None else seed,
    )
    return UAVVecMonitor(venv)


def make_model(config: TrainConfig, env: Any):
    """A fresh SB3 model of ``config.algo`` on ``env`` with the configured hyperparameters and
    the network of ``config.policy`` (:func:`baselines.training.learners.policy_spec`); the imitation
    algorithms get a PPO model. With ``config.init_from`` the policy starts from that run's
    weights (the same network is required)."""
    hp = {k: v for k, v in config.hp.items() if k not in IMITATION_DEFAULTS}
    hp.pop("net_arch", None)
    hp.pop("features_dim", None)
    policy, policy_kwargs = policy_spec(config)
    cls = algo_class(config.algo)
    model = cls(
        policy,
        env,
        seed=config.seed,
        device="cpu",
        verbose=0,
        policy_kwargs=policy_kwargs,
        **hp,
    )
    if config.init_from is not None:
        from baselines.training.ppo_config import WEIGHTS_NAME

        src_dir = FilePath(config.init_from)
        if src_dir.suffix == ".pt" or (src_dir.is_dir() and (src_dir / WEIGHTS_NAME).is_file()):
            raise ValueError(
                f"init_from={config.init_from!r} is a batched-PPO run: --init-from starts an SB3 "
                "model from an SB3 run (uavthreat train --engine sb3)."
            )
        path, src_config = run_config(config.init_from, "init_from")
        src = load_model(path, src_config)
        try:
            model.policy.load_state_dict(src.policy.state_dict())
        except RuntimeError as exc:
            raise ValueError(
                f"init_from={config.init_from!r} has another network than policy="
                f"{config.policy!r}: give the run's --policy and --observation ({exc})"
            ) from None
    return model


def record_path(model_path: str | os.PathLike) -> FilePath:
    """The record of a model file: ``model.zip`` -> ``model.json``."""
    return FilePath(model_path).with_suffix(".json")


def config_digest(config: TrainConfig) -> str:
    """sha256 of ``config`` as ``config.json`` holds it (a record names the run it belongs to)."""
    text = json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def save_model(model: Any, path: str | os.PathLike, record: dict[str, Any] | None = None) -> None:
    """``model.save`` atomically: into a temporary file of the same directory, then renamed
    over ``path``; on any error (a full disk) the old file is kept and the temporary removed.

    With ``record`` (``num_timesteps``, ``config_sha256``, ``finished``), the record of
    :func:`record_path` is written first, with the sha256 of the bytes saved: a run killed
    between the two leaves a record that matches no zip, never a zip without its record.
    """
    buffer = io.BytesIO()
    model.save(buffer)
    data = buffer.getvalue()
    if record is not None:
        doc = {"format": RECORD_FORMAT, "version": 1, **record}
        doc["sha256"] = hashlib.sha256(data).hexdigest()
        write_json(record_path(path), doc)
    with atomic_write(path, "wb") as f:
        f.write(data)


def read_regular_file(path: str | os.PathLike, limit: int, what: str = "") -> bytes:
    """:func:`baselines.files.read_regular_file` raising :class:`ModelFileError`."""
    return read_file(path, limit, what, error=ModelFileError)


def _open_zip(name: str, data: bytes) -> zipfile.ZipFile:
    """``data`` as a zip whose central directory is small and not zip64 (checked first)."""

    def fail(why: str) -> ModelFileError:
        return ModelFileError(
            f"{name!r} is not a model file of 'uavthreat train' ({why}): give the model.zip "
            "of a training run."
        )

    end = data.rfind(b"PK\x05\x06", max(0, len(data) - 22 - 0xFFFF))
    if end < 0 or len(data) - end < 22:
        raise fail("not a zip archive")
    _, _, _, _, count, size, _, _ = struct.unpack("<IHHHHIIH", data[end : end + 22])
    if end >= 20 and data[end - 20 : end - 16] == b"PK\x06\x07":
        raise fail("a zip64 archive")
    if size > MAX_DIRECTORY_BYTES or count > 64:
        raise fail(f"a zip directory of {count} members in {size} bytes")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, ValueError, EOFError, NotImplementedError) as exc:
        raise fail(f"a damaged zip: {exc}") from None
    names = [i.filename for i in archive.infolist()]
    if len(set(names)) != len(names):
        raise fail("a member named twice")
    for info in archive.infolist():
        if info.filename.startswith("/") or ".." in info.filename.split("/"):
            raise fail(f"a member path {short(info.filename)}")
        if info.flag_bits & 0x1:
            raise fail(f"the encrypted member {short(info.filename)}")
    return archive


def read_weights(
    path: str | os.PathLike, members: tuple[str, ...] = (POLICY_MEMBER,), data: bytes | None = None
) -> dict[str, Any]:
    """``{member: state dict}`` of ``members`` of the model zip at ``path`` (or its ``data``).

    Each member is read with ``torch.load(..., weights_only=True)`` (tensors, numbers and
    containers only); ``data`` and its pickled entries are never touched.
    """
    import torch

    name = os.fspath(path)
    if data is None:
        data = read_regular_file(path, MAX_MODEL_BYTES, "the model")
    archive = _open_zip(name, data)
    out: dict[str, Any] = {}
    with archive:
        for member in members:
            try:
                info = archive.getinfo(member)
            except KeyError:
                raise ModelFileError(
                    f"{name!r} has no {member!r}: give the model.zip of a training run."
                ) from None
            if info.file_size > MAX_MODEL_BYTES:
                raise ModelFileError(f"{name!r}: its {member!r} declares {info.file_size} bytes.")
            try:
                raw = archive.read(member)
                state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
            except Exception as exc:  # damaged, or more than plain weights (a pickled object)
                first = (str(exc).strip().splitlines() or [""])[0][:200]
                raise ModelFileError(
                    f"{name!r}: its {member!r} is not plain weights ({type(exc).__name__}: "
                    f"{first}); it is refused, nothing in it was run."
                ) from None
            if not isinstance(state, dict):
                raise ModelFileError(
                    f"{name!r}: its {member!r} holds {type(state).__name__}, not a state dict."
                )
            out[member] = state
    if POLICY_MEMBER in out:
        state = out[POLICY_MEMBER]
        bad = [k for k, v in state.items() if not (isinstance(k, str) and torch.is_tensor(v))]
        if bad:
            raise ModelFileError(
                f"{name!r}: its {POLICY_MEMBER!r} holds {short(bad[0])}, not named tensors."
            )
    return out


def load_weights(model: Any, weights: dict[str, Any], path: str | os.PathLike) -> None:
    """Load ``weights`` (of :func:`read_weights`) into ``model``: the policy with
    ``strict=True`` and, when given, its optimizer's state. A network of another shape (a
    checkpoint trained on another observation) is a :class:`ModelFileError` naming ``path``."""
    name = os.fspath(path)
    try:
        model.policy.load_state_dict(weights[POLICY_MEMBER], strict=True)
        if OPTIMIZER_MEMBER in weights:
            model.policy.optimizer.load_state_dict(weights[OPTIMIZER_MEMBER])
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError) as exc:
        first = (str(exc).strip().splitlines() or [""])[0][:200]
        raise ModelFileError(
            f"{name!r} holds the weights of another network than this run's ({first}): give "
            "a model of the run of this config.json."
        ) from None


def load_model(
    path: str | os.PathLike,
    config: TrainConfig,
    env: Any = None,
    *,
    data: bytes | None = None,
    optimizer: bool = False,
):
    """The model of ``config`` with the weights of the model zip at ``path`` (module doc).

    ``env`` is the environment to build it on (default: one of :func:`make_vec_env`, closed
    again and detached, as ``PPO.load`` without an env); ``optimizer`` also restores the
    optimizer's state (to resume training).
    """
    members = (POLICY_MEMBER, OPTIMIZER_MEMBER) if optimizer else (POLICY_MEMBER,)
    weights = read_weights(path, members, data)
    own_env = env is None
    if own_env:
        env = make_vec_env(config)
    try:
        model = make_model(_without_init(config), env)
    finally:
        if own_env:
            env.close()
    if own_env:
        model.env = None
    load_weights(model, weights, path)
    return model


def _without_init(config: TrainConfig) -> TrainConfig:
    # the weights come from the file: the run's init_from is not read again
    if config.init_from is None:
        return config
    return TrainConfig.from_dict({**config.to_dict(), "init_from": None})


def read_record(
    model_path: str | os.PathLike, data: bytes | None, config: TrainConfig
) -> dict[str, Any]:
    """The validated record of the model zip at ``model_path`` whose bytes are ``data``.

    ``ModelFileError`` says why the zip cannot be trusted as a model of this run: no record,
    a record that is not one, a sha256 that does not match ``data`` (the zip was replaced or
    damaged), another run's config, or a step count that is not a whole number >= 0. With
    ``data=None`` the sha256 is not checked: the record is then only a claim (to order
    checkpoints before reading them), to be checked with the bytes before any use.
    """
    rec_path = record_path(model_path)
    if not os.path.lexists(rec_path):
        raise ModelFileError(
            f"it has no record {os.fspath(rec_path)!r} (not written by this run, or by an "
            "earlier version), so its steps are unknown"
        )
    raw = read_regular_file(rec_path, MAX_RECORD_BYTES, "its record")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ModelFileError(f"its record {os.fspath(rec_path)!r} is not JSON ({exc}).") from None
    if not isinstance(doc, dict) or doc.get("format") != RECORD_FORMAT:
        raise ModelFileError(f"{os.fspath(rec_path)!r} is not a model record: {short(doc)}.")
    if type(doc.get("version")) is not int or doc["version"] != 1:
        raise ModelFileError(
            f"{os.fspath(rec_path)!r} has version {short(doc.get('version'))}: this release "
            "reads version 1."
        )
    if data is not None and doc.get("sha256") != hashlib.sha256(data).hexdigest():
        raise ModelFileError(
            f"its record {os.fspath(rec_path)!r} was written for other bytes (the zip was "
            "replaced or damaged since)."
        )
    if doc.get("config_sha256") != config_digest(config):
        raise ModelFileError(f"its record {os.fspath(rec_path)!r} belongs to another config.")
    steps = doc.get("num_timesteps")
    if type(steps) is not int or steps < 0:
        raise ModelFileError(
            f"its record {os.fspath(rec_path)!r} has num_timesteps={short(steps)}: not a whole "
            "number >= 0."
        )
    if type(doc.get("finished", False)) is not bool:
        raise ModelFileError(f"its record {os.fspath(rec_path)!r} has a finished that is no bool.")
    return doc


def run_config(
    model_path: str | os.PathLike, flag: str = "--model"
) -> tuple[FilePath, TrainConfig]:
    """``(DIR/model.zip, its TrainConfig)`` of a run directory or its ``model.zip``."""
    path = FilePath(model_path)
    if path.is_dir():
        path = path / MODEL_NAME
    if not path.is_file():
        raise ValueError(
            f"{flag} {os.fspath(model_path)!r} is not a file: give DIR/model.zip of a training run."
        )
    cfg_path = path.parent / CONFIG_NAME
    data = read_config_json(
        cfg_path, "the model needs the config.json that 'uavthreat train' writes next to it."
    )
    if not isinstance(data, dict) or data.get("format") != "uavthreat-train-config":
        raise ValueError(f"{os.fspath(cfg_path)!r} is not a uavthreat training config.")
    return path, TrainConfig.from_dict(data)
