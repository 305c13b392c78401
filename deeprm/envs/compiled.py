"""Table-compiled fast paths of the pure dynamics, built *from* the pure functions.

The readable step functions in ``three_buttons.py`` / ``rendezvous.py`` are the reference.
For speed, what they compute is enumerated once into lookup tables, so a batched step
becomes a handful of gathers. The random inputs only matter through small classes: the
slip uniform through ``k`` (0 intended, 1 left turn, 2 right turn) and the coin through
``c = u_coin < sync_prob``. Tests check that both paths agree on the same noise.

* ``CompiledIsolated``: an isolated env's whole state (its cell and its flags) is one index
  ``s = cell * 2**F + flag_bits``; ``next[s, a, k, c]``, ``label[...]``, ``done[...]``
  (the isolated env adds its counterfactual labels on the same rows).
* ``FastTeam``: per-agent move tables with slip and the agent's door folded in
  (``move[agent, door_open, cell, a, k]``, each agent's offset into them gathered by the
  flag bits), and, when small enough, the event logic compiled over (flag bits, which
  event-relevant cell each agent stands on).
"""

from __future__ import annotations

import itertools

import torch

from deeprm.envs.dynamics import Dynamics
from deeprm.envs.grid import N_ACTIONS, StepOut

_MAX_ENTRIES = 1 << 22


def _slip_reps(slip: float) -> torch.Tensor:
    """One representative slip uniform per class k = 0 (intended), 1 (left), 2 (right)."""
    return torch.tensor([0.0, 1.0 - 0.75 * slip, 1.0 - 0.25 * slip])


def slip_bounds(slip: float, device: torch.device | str | None = None) -> torch.Tensor:
    """Class boundaries of the slip uniform, for :func:`slip_class`."""
    return torch.tensor([1.0 - slip, 1.0 - slip / 2], device=device)


def slip_class(u_slip: torch.Tensor, bounds: torch.Tensor) -> torch.Tensor:
    """The class k (0 intended, 1 left, 2 right) of each slip uniform, as
    :func:`deeprm.envs.grid.slip_actions` decides it: ``u >= 1 - slip`` turns, and
    ``u >= 1 - slip/2`` turns right."""
    return torch.bucketize(u_slip.contiguous(), bounds, right=True)


def _flag_weights(n_flags: int, device: torch.device | str | None) -> torch.Tensor:
    return 1 << torch.arange(n_flags, device=device)


def _bit_pattern(flags: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``flags [B, F]`` bool -> their bit pattern ``[B]`` (an integer matmul on the CPU,
    where it is the fastest; CUDA has none)."""
    if flags.device.type == "cpu":
        return flags.long() @ weights
    return (flags.long() * weights).sum(-1)


def _bits_table(n_flags: int, device: torch.device | str | None) -> torch.Tensor:
    """``[2**F, F]`` bool: the flags of each flag-bit pattern."""
    ints = torch.arange(1 << n_flags, device=device)
    return (ints[:, None] >> torch.arange(n_flags, device=device)) & 1 == 1


class CompiledIsolated:
    """An isolated env's dynamics as lookup tables over its state index ``s``."""

    def __init__(self, dyn: Dynamics) -> None:
        if dyn.n_movers != 1:
            raise ValueError("CompiledIsolated needs a one-agent (isolated) dynamics")
        g, dev = dyn.grid, dyn.device
        self.dyn, self.slip, self.sync_prob = dyn, dyn.slip, dyn.sync_prob
        self.n_flags = f = len(dyn.flag_names)
        self.n_cells = hw = g.height * g.width
        self.n_states = hw << f
        if self.n_states * N_ACTIONS * 6 > _MAX_ENTRIES * 4:
            raise ValueError(f"state space too large to compile: {self.n_states} states")
        s, a, k, c = (t.reshape(-1) for t in torch.meshgrid(
            torch.arange(self.n_states), torch.arange(N_ACTIONS), torch.arange(3),
            torch.arange(2), indexing="ij"))
        s, a, k, c = s.to(dev), a.to(dev), k.to(dev), c.to(dev)
        # each table row's state and coin, for tables built on these (the isolated env's
        # counterfactual labels): row ((s * 5 + a) * 3 + k) * 2 + c
        self.row_state, self.row_coin = s, c == 1
        self._bits = _bits_table(f, dev)
        cells, flags = (s >> f)[:, None], self._bits[s & ((1 << f) - 1)]
        u_slip = _slip_reps(self.slip).to(dev)[k][:, None]
        u_coin = torch.where(c == 1, 0.0, 1.0 - 1e-6).to(dev)
        out = dyn.step(cells, flags, a[:, None], u_slip, u_coin)
        self.next = self.encode(out.cells, out.flags)
        self.label, self.done = out.label, out.done
        self._bounds = slip_bounds(self.slip, dev)

    def encode(self, cells: torch.Tensor, flags: torch.Tensor) -> torch.Tensor:
        """``cells [B, 1]``, ``flags [B, F]`` -> state index ``[B]``."""
        w = _flag_weights(self.n_flags, flags.device)
        return (cells[:, 0] << self.n_flags) | (flags.long() * w).sum(-1)

    def decode(self, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """State index ``[B]`` -> ``cells [B, 1]``, ``flags [B, F]``."""
        return (s >> self.n_flags)[:, None], self._bits[s & ((1 << self.n_flags) - 1)]

    def cell(self, s: torch.Tensor) -> torch.Tensor:
        return s >> self.n_flags

    def initial(self, batch: int) -> torch.Tensor:
        return self.encode(*self.dyn.initial(batch))

    def index(self, s: torch.Tensor, actions: torch.Tensor, u_slip: torch.Tensor,
              u_coin: torch.Tensor) -> torch.Tensor:
        """The table row ``[B]`` of each step: ``((s * 5 + a) * 3 + k) * 2 + c``, ``k`` the
        slip class of ``u_slip`` and ``c = u_coin < sync_prob``."""
        kc = torch.add(u_coin < self.sync_prob, slip_class(u_slip, self._bounds), alpha=2)
        return torch.add(torch.add(kc, actions, alpha=6), s, alpha=6 * N_ACTIONS)

    def step(self, s: torch.Tensor, actions: torch.Tensor, u_slip: torch.Tensor,
             u_coin: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``s [B]``, ``actions [B]``, uniforms ``[B]`` -> ``(s', label, done)``."""
        idx = self.index(s, actions, u_slip, u_coin)
        return (self.next.index_select(0, idx), self.label.index_select(0, idx),
                self.done.index_select(0, idx))


class FastTeam:
    """Team dynamics with move tables and, where feasible, compiled event tables.

    Same interface and results as the reference :class:`Dynamics` it wraps.
    """

    def __init__(self, dyn: Dynamics) -> None:
        g, dev, n = dyn.grid, dyn.device, dyn.n_movers
        self.dyn, self.slip, self.n_movers = dyn, dyn.slip, n
        self._bounds = slip_bounds(self.slip, dev)
        self.propositions, self.flag_names = dyn.propositions, dyn.flag_names
        self.grid, self.device = g, dev
        hw = g.height * g.width
        door_flags = dyn.door_flags()
        self._door_idx = torch.tensor([-1 if d is None else d for d in door_flags], device=dev)
        self._has_doors = any(d is not None for d in door_flags)
        # move[agent, open, cell, a, k] with slip and the agent's own door folded in
        cells = torch.arange(hw, device=dev)
        tables = []
        for i in range(n):
            per_open = []
            for is_open in (False, True):
                c, a, k = (t.reshape(-1) for t in torch.meshgrid(
                    cells, torch.arange(N_ACTIONS, device=dev), torch.arange(3, device=dev),
                    indexing="ij"))
                cc = c[:, None].expand(-1, n).clone()
                aa = torch.full_like(cc, 4)
                aa[:, i] = a
                uu = _slip_reps(self.slip).to(dev)[k][:, None].expand(-1, n)
                opened = torch.full((cc.shape[0], n), is_open, device=dev)
                per_open.append(dyn._move(cc, aa, uu, opened)[:, i]
                                if self._has_doors else dyn._move(cc, aa, uu)[:, i])
            tables.append(torch.stack(per_open))
        self._move = torch.stack(tables).reshape(-1)  # [(n * 2 * hw * 5 * 3)]
        self._agent_off = (torch.arange(n, device=dev) * 2 * hw * N_ACTIONS * 3)[None]
        self._open_off = hw * N_ACTIONS * 3
        f = len(dyn.flag_names)
        self._w = _flag_weights(f, dev)
        # each agent's offset into the move table per flag-bit pattern (its block, and the
        # open half where its door is open), so that a step gathers it: [2**F, n]
        self._offsets = None
        if (1 << f) * n <= _MAX_ENTRIES:
            self._offsets = self._agent_off + self._door_offset(_bits_table(f, dev))
        self._compile_events()

    def _door_offset(self, flags: torch.Tensor) -> torch.Tensor:
        """``flags [B, F]`` -> ``[B, n]``: each agent's offset into the open half of the move
        table where its door is open, or where it has no door (no doors at all: 0)."""
        if not self._has_doors:
            return torch.zeros(flags.shape[0], 1, dtype=torch.long, device=flags.device)
        opened = flags[:, self._door_idx.clamp(min=0)] | (self._door_idx < 0)
        return opened.long() * self._open_off

    def _compile_events(self) -> None:
        dyn, dev, f, n = self.dyn, self.device, len(self.dyn.flag_names), self.n_movers
        hw = self.grid.height * self.grid.width
        specials = [list(dyn.special_cells(i)) for i in range(n)]
        n_classes = [len(sp) + 1 for sp in specials]
        total = (1 << f) * int(torch.tensor(n_classes).prod())
        self._events_compiled = total <= _MAX_ENTRIES
        if not self._events_compiled:
            return
        code = torch.full((n, hw), 0, dtype=torch.long, device=dev)
        reps = []
        for i, sp in enumerate(specials):
            others = [c for c in range(hw) if c not in sp]
            code[i] = len(sp)
            for j, c in enumerate(sp):
                code[i, c] = j
            reps.append(sp + [others[0] if others else sp[0]])
        stride = torch.ones(n, dtype=torch.long)
        for i in range(n - 2, -1, -1):
            stride[i] = stride[i + 1] * n_classes[i + 1]
        # each agent's event-cell class, already times its stride in the combination
        self._code_flat = (code * stride.to(dev)[:, None]).reshape(-1)
        self._code_off = (torch.arange(n, device=dev) * hw)[None]
        self._n_codes = int(stride[0] * n_classes[0])
        combos = torch.tensor(list(itertools.product(*[range(m) for m in n_classes])),
                              device=dev)  # [C, n], row order matches stride
        rep = torch.tensor([r + [0] * (max(n_classes) - len(r)) for r in reps], device=dev)
        new_cells = rep[torch.arange(n, device=dev), combos]  # [C, n]
        bits = _bits_table(f, dev)
        fl = bits.repeat_interleave(new_cells.shape[0], 0)
        out = dyn.events(fl, new_cells.repeat(1 << f, 1))
        self._ev_label, self._ev_done = out.label, out.done
        self._ev_flags = out.flags

    def initial(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        return self.dyn.initial(batch)

    def step(self, cells: torch.Tensor, flags: torch.Tensor, actions: torch.Tensor,
             u_slip: torch.Tensor, u_coin: torch.Tensor) -> StepOut:
        k = slip_class(u_slip, self._bounds)
        # idx = agent and door offset + (cell * 5 + a) * 3 + k, with fused multiply-adds
        idx = torch.add(torch.add(k, actions, alpha=3), cells, alpha=3 * N_ACTIONS)
        bits = None
        if self._offsets is not None:
            bits = _bit_pattern(flags, self._w)
            idx = idx + self._offsets.index_select(0, bits)
        else:
            idx = idx + self._agent_off + self._door_offset(flags)
        new = self._move.index_select(0, idx.reshape(-1)).view_as(cells)
        if not self._events_compiled:
            return self.dyn.events(flags, new)
        codes = self._code_flat.index_select(0, (new + self._code_off).reshape(-1))
        e = (_bit_pattern(flags, self._w) if bits is None else bits) * self._n_codes + (
            codes.view_as(new).sum(-1))
        return StepOut(new, self._ev_flags.index_select(0, e), self._ev_label.index_select(0, e),
                       self._ev_done.index_select(0, e))
