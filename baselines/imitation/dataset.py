"""The labelled states of imitation (:class:`Dataset`), stored compactly.

A :class:`Dataset` stores each observation as the difference to a base observation of its
episode (the ``grid`` image of a UAV differs from the episode's first one in a few cells), so
300k grid states of a 30x30 map take megabytes, not gigabytes; writing the differences in and
reading observations out are compiled loops. :mod:`baselines.imitation.dagger` fills it (rollouts)
and trains on it (behaviour cloning, DAgger).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["Dataset"]


@numba.njit(cache=True)
def _materialise(bases, base_of, idx, val, off, rows):
    """(len(rows), F) observations: each row's base with its stored differences written in."""
    out = np.empty((len(rows), bases.shape[1]), dtype=np.float32)
    for k in range(len(rows)):
        r = rows[k]
        out[k] = bases[base_of[r]]
        for p in range(off[r], off[r + 1]):
            out[k, idx[p]] = val[p]
    return out


@numba.njit(cache=True)
def _differences(flat, bases, base_ids):
    """``(idx, val, lens)``: the positions and values where each row of ``flat`` differs from
    its base row, row after row, and the count of each row."""
    n, F = flat.shape
    lens = np.zeros(n, dtype=np.int64)
    for k in range(n):
        b = bases[base_ids[k]]
        for j in range(F):
            if flat[k, j] != b[j]:
                lens[k] += 1
    idx = np.empty(lens.sum(), dtype=np.int32)
    val = np.empty(lens.sum(), dtype=np.float32)
    p = 0
    for k in range(n):
        b = bases[base_ids[k]]
        for j in range(F):
            if flat[k, j] != b[j]:
                idx[p] = j
                val[p] = flat[k, j]
                p += 1
    return idx, val, lens


class _Packed(NamedTuple):
    """The stored chunks of a :class:`Dataset`, joined: N states, P stored differences."""

    groups: NDArray[np.int64]  # (N,) base id of each state
    idx: NDArray[np.int32]  # (P,) flat position of each difference
    val: NDArray[np.float32]  # (P,) its value
    off: NDArray[np.int64]  # (N + 1,) state r's differences are idx[off[r]:off[r + 1]]
    optimal: NDArray[np.bool_]  # (N, D)
    masks: NDArray[np.bool_]  # (N, D)
    weights: NDArray[np.float32]  # (N,)


def _packed(name: str, doc: str) -> property:
    """A read-only property: the field ``name`` of the dataset's packed arrays."""
    return property(lambda self: getattr(self._pack(), name), doc=doc)


class Dataset:
    """Labelled states: observations (stored as sparse differences to per-episode bases), the
    expert's optimal-move sets (N, D), action masks (N, D) and sample weights (N,)."""

    def __init__(self, obs_shape: tuple[int, ...], n_actions: int) -> None:
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.n_actions = int(n_actions)
        self._bases: list[NDArray[np.float32]] = []
        self._base_of: list[NDArray[np.int64]] = []
        self._idx: list[NDArray[np.int32]] = []
        self._val: list[NDArray[np.float32]] = []
        self._len: list[NDArray[np.int64]] = []
        self._opt: list[NDArray[np.bool_]] = []
        self._mask: list[NDArray[np.bool_]] = []
        self._w: list[NDArray[np.float32]] = []
        self._n_bases = 0
        self._base_keys: dict[bytes, int] = {}
        self._packed: _Packed | None = None

    def __len__(self) -> int:
        return int(sum(len(o) for o in self._opt))

    def add_bases(self, obs: NDArray[np.float32]) -> NDArray[np.int64]:
        """Register base observations (K, *obs_shape); return their ids. Identical rows (the
        first observations of the episodes of one map) share one id: a base is a map's group."""
        flat = np.ascontiguousarray(obs, dtype=np.float32).reshape(len(obs), -1)
        ids = np.empty(len(flat), dtype=np.int64)
        new = []
        for j, row in enumerate(flat):
            key = row.tobytes()
            got = self._base_keys.get(key)
            if got is None:
                got = self._base_keys[key] = self._n_bases + len(new)
                new.append(row)
            ids[j] = got
        if new:
            self._bases.append(np.stack(new))
            self._n_bases += len(new)
        self._packed = None
        return ids

    def add(
        self,
        obs: NDArray[np.float32],
        base_ids: NDArray[np.int64],
        optimal: NDArray[np.bool_],
        mask: NDArray[np.bool_],
        weight: NDArray[np.float32] | None = None,
    ) -> None:
        """Add N states: ``obs`` (N, *obs_shape) with the id of their base (from
        :meth:`add_bases`), optimal sets and masks (N, D), weights (N,) (default 1)."""
        n = len(obs)
        if n == 0:
            return
        flat = np.ascontiguousarray(obs, dtype=np.float32).reshape(n, -1)
        base_ids = np.asarray(base_ids, dtype=np.int64).reshape(n)
        if n and (base_ids.min() < 0 or base_ids.max() >= self._n_bases):
            raise IndexError(f"base_ids must lie in [0, {self._n_bases}): ids from add_bases.")
        idx, val, lens = _differences(flat, self._all_bases(), base_ids)
        self._base_of.append(base_ids)
        self._idx.append(idx)
        self._val.append(val)
        self._len.append(lens)
        self._opt.append(np.asarray(optimal, dtype=bool).reshape(n, self.n_actions))
        self._mask.append(np.asarray(mask, dtype=bool).reshape(n, self.n_actions))
        w = np.ones(n, np.float32) if weight is None else np.asarray(weight, np.float32)
        self._w.append(w.reshape(n))
        self._packed = None

    def _all_bases(self) -> NDArray[np.float32]:
        if len(self._bases) > 1:
            self._bases = [np.concatenate(self._bases)]
        return self._bases[0]

    def _pack(self) -> _Packed:
        if self._packed is None:
            lens = np.concatenate(self._len)
            off = np.concatenate([[0], np.cumsum(lens)])
            self._packed = _Packed(
                np.concatenate(self._base_of),
                np.concatenate(self._idx),
                np.concatenate(self._val),
                off,
                np.concatenate(self._opt),
                np.concatenate(self._mask),
                np.concatenate(self._w),
            )
        return self._packed

    def observations(self, rows: NDArray[np.int64]) -> NDArray[np.float32]:
        """The observations (len(rows), *obs_shape) of the given states."""
        p = self._pack()
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if len(rows) and (rows.min() < 0 or rows.max() >= len(p.groups)):
            raise IndexError(f"rows must lie in [0, {len(p.groups)}): the states of the dataset.")
        x = _materialise(self._all_bases(), p.groups, p.idx, p.val, p.off, rows)
        return x.reshape(len(rows), *self.obs_shape)

    groups = _packed("groups", "(N,) base id of every state (a map's episodes share it).")
    optimal = _packed("optimal", "(N, D) the expert's optimal moves of every state.")
    masks = _packed("masks", "(N, D) the legal moves of every state.")
    weights = _packed("weights", "(N,) the sample weight of every state.")

    @property
    def nbytes(self) -> int:
        """Memory of the stored arrays [bytes]."""
        if not self._opt:
            return 0
        return int(sum(a.nbytes for a in self._pack()) + self._all_bases().nbytes)
