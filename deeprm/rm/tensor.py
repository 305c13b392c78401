"""Batched tensor form of an RM, for training: delta_u and delta_r on whole batches at once.

Labels are int64 bitmasks over an ``alphabet`` (default: the RM's propositions): bit ``k`` is set
exactly when ``alphabet[k]`` is in the label. Alphabet propositions the RM does not know are
ignored, and RM propositions missing from the alphabet are always false. States are indices into
``rm.states``.

Two implementations give identical results (``method``):

* ``"table"``: a dense table ``next[u, c]`` over the RM's own m propositions (``c`` the label
  compressed to m bits by a shift-and-gather), so that a step is two indexing operations. Used by
  ``"auto"`` when ``2**m * |U| <= max_table_entries``.
* ``"edges"``: edge matching with per-state padded ``(pos_mask, neg_mask, dst)`` tensors over the
  alphabet bits: an edge fires when ``label & pos == pos`` and ``label & neg == 0``.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Sequence
from typing import Literal

import torch

from deeprm.rm.errors import RMError
from deeprm.rm.machine import RewardMachine

MAX_ALPHABET = 63  # bits of a non-negative int64


def label_to_bits(label: Iterable[str], alphabet: Sequence[str]) -> int:
    """The bitmask of a label: bit k set <=> ``alphabet[k]`` in the label."""
    index = {p: k for k, p in enumerate(alphabet)}
    bits = 0
    for p in label:
        if p not in index:
            raise RMError(f"label proposition {p!r} is not in the alphabet {tuple(alphabet)}")
        bits |= 1 << index[p]
    return bits


def bits_to_label(bits: int, alphabet: Sequence[str]) -> frozenset[str]:
    """The label of a bitmask (bits beyond the alphabet are an error)."""
    bits = int(bits)
    if bits < 0 or bits >> len(alphabet):
        raise RMError(f"bitmask {bits} has bits outside the {len(alphabet)}-letter alphabet")
    return frozenset(p for k, p in enumerate(alphabet) if bits >> k & 1)


def labels_to_tensor(
    labels: Iterable[Iterable[str]], alphabet: Sequence[str], device: torch.device | str = "cpu"
) -> torch.Tensor:
    """A LongTensor of the bitmasks of several labels."""
    return torch.tensor([label_to_bits(lab, alphabet) for lab in labels], device=device)


class TensorRM:
    """``rm`` on batches of (state index, label bitmask) tensors; see the module docstring.

    Attributes: ``rm``, ``alphabet``, ``n_states``, ``u0`` and ``uA`` (state indices),
    ``method`` (``"table"`` or ``"edges"``) and ``device``.
    """

    _TENSORS = ("_bit_pos", "_table", "_table_t", "_pos", "_neg", "_dst", "_seq_bits", "_seq_next")

    def __init__(
        self,
        rm: RewardMachine,
        alphabet: Sequence[str] | None = None,
        device: torch.device | str = "cpu",
        method: Literal["auto", "table", "edges"] = "auto",
        max_table_entries: int = 1 << 20,
    ) -> None:
        self.rm = rm
        self.alphabet = tuple(rm.propositions if alphabet is None else alphabet)
        if len(self.alphabet) > MAX_ALPHABET or len(set(self.alphabet)) != len(self.alphabet):
            raise RMError(f"the alphabet must be at most {MAX_ALPHABET} distinct propositions")
        self.n_states, self.u0, self.uA = rm.n_states, rm.index(rm.u0), rm.index(rm.uA)
        bit = {p: k for k, p in enumerate(self.alphabet)}
        self._known = [p for p in rm.propositions if p in bit]  # RM propositions labels can hold
        entries = (1 << len(self._known)) * self.n_states
        if method not in ("auto", "table", "edges"):
            raise RMError(f"unknown method {method!r} (expected auto, table or edges)")
        if method == "table" and entries > max_table_entries:
            raise RMError(f"a dense table needs {entries} entries (> {max_table_entries})")
        self.method = (
            "table"
            if method == "table" or (method == "auto" and entries <= max_table_entries)
            else "edges"
        )
        self._bit_pos = torch.tensor([bit[p] for p in self._known], dtype=torch.long)
        self._build_edges(bit)
        if self.method == "table":
            self._build_table()
        else:
            self._table = self._table_t = torch.empty(0, dtype=torch.long)
        self._seq_bits = torch.tensor(sorted(bit[p] for p in self._known), dtype=torch.long)
        self._seq_next = self.step_all(1 << self._seq_bits)[0]  # [n_known, |U|]: after each event
        self._move(device)

    # -- construction --------------------------------------------------------------------------
    def _build_edges(self, bit: dict[str, int]) -> None:
        """Padded per-state edge tensors ``[|U|, K]`` over the alphabet bits."""
        rows: list[list[tuple[int, int, int]]] = [[] for _ in range(self.n_states)]
        for edge in self.rm.edges:
            if not edge.positives <= bit.keys():
                continue  # a positive literal on a proposition labels never hold: never fires
            pos = sum(1 << bit[p] for p in edge.positives)
            neg = sum(1 << bit[p] for p in edge.negatives if p in bit)
            rows[self.rm.index(edge.src)].append((pos, neg, self.rm.index(edge.dst)))
        k = max(1, max(len(r) for r in rows))
        pad = (-1, 0, 0)  # pos = every bit: never satisfied, as labels are non-negative
        rows = [r + [pad] * (k - len(r)) for r in rows]
        data = torch.tensor(rows, dtype=torch.long)  # [|U|, K, 3]
        self._pos, self._neg, self._dst = data.unbind(-1)

    def _build_table(self) -> None:
        """``table[u, c]``: the state after the compressed label ``c`` in ``u``, filled edge by
        edge (independently of the edge-matching path, which the tests compare it with)."""
        rm_bit = {p: j for j, p in enumerate(self._known)}
        codes = torch.arange(1 << len(self._known), dtype=torch.long)
        table = torch.arange(self.n_states, dtype=torch.long)[:, None].repeat(1, len(codes))
        for edge in self.rm.edges:
            if not edge.positives <= rm_bit.keys():
                continue  # needs a proposition that labels never hold
            pos = sum(1 << rm_bit[p] for p in edge.positives)
            neg = sum(1 << rm_bit[p] for p in edge.negatives if p in rm_bit)
            sat = ((codes & pos) == pos) & ((codes & neg) == 0)
            table[self.rm.index(edge.src), sat] = self.rm.index(edge.dst)
        self._table = table
        self._table_t = table.T.contiguous()

    def _move(self, device: torch.device | str) -> None:
        for name in self._TENSORS:
            setattr(self, name, getattr(self, name).to(device))
        self.device = torch.device(device)

    def to(self, device: torch.device | str) -> TensorRM:
        """A copy of this RM with its tensors on ``device``."""
        out = copy.copy(self)
        out._move(device)
        return out

    # -- stepping ------------------------------------------------------------------------------
    def _compress(self, label: torch.Tensor) -> torch.Tensor:
        """Alphabet bitmask -> bitmask over the RM's known propositions (table index)."""
        bits = (label[..., None] >> self._bit_pos) & 1
        return (bits << torch.arange(len(self._known), device=label.device)).sum(-1)

    def _step_all_edges(self, label: torch.Tensor) -> torch.Tensor:
        lab = label[..., None, None]
        sat = ((lab & self._pos) == self._pos) & ((lab & self._neg) == 0)  # [..., |U|, K]
        first = sat.to(torch.uint8).argmax(-1, keepdim=True)
        nxt = torch.gather(self._dst.expand(sat.shape), -1, first).squeeze(-1)
        return torch.where(sat.any(-1), nxt, torch.arange(self.n_states, device=label.device))

    def _reward(self, u: torch.Tensor, u_next: torch.Tensor) -> torch.Tensor:
        return ((u_next == self.uA) & (u != self.uA)).to(torch.float32)

    def step(self, u: torch.Tensor, label: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(delta_u(u, L), delta_r(u, u'))`` for LongTensors ``u`` and ``label`` of one shape."""
        if self.method == "table":
            u_next = self._table[u, self._compress(label)]
        else:
            lab = label[..., None]
            pos, neg = self._pos[u], self._neg[u]  # [..., K]
            sat = ((lab & pos) == pos) & ((lab & neg) == 0)
            first = sat.to(torch.uint8).argmax(-1, keepdim=True)
            nxt = torch.gather(self._dst[u], -1, first).squeeze(-1)
            u_next = torch.where(sat.any(-1), nxt, u)
        return u_next, self._reward(u, u_next)

    def step_all(self, label: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The step from every RM state at once: ``(u_next, r)``, each ``[..., |U|]``."""
        if self.method == "table":
            u_next = self._table_t[self._compress(label)]
        else:
            u_next = self._step_all_edges(label)
        return u_next, self._reward(torch.arange(self.n_states, device=label.device), u_next)

    def step_sequential(
        self, u: torch.Tensor, label: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The original's semantics: the label's events are applied one at a time, in alphabet
        bit order; the reward is 1 if uA is entered at any point."""
        v = u
        for j in range(len(self._known)):
            has = ((label >> self._seq_bits[j]) & 1).bool()
            v = torch.where(has, self._seq_next[j][v], v)
        return v, self._reward(u, v)

    def is_final(self, u: torch.Tensor) -> torch.Tensor:
        """Whether each state index is uA."""
        return u == self.uA

    def __repr__(self) -> str:
        return (
            f"TensorRM(states={self.n_states}, alphabet={len(self.alphabet)}, "
            f"method={self.method!r}, device={self.device})"
        )
