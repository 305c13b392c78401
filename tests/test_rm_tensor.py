"""TensorRM against the Python semantics, for every library RM and both implementations."""

from __future__ import annotations

import itertools

import pytest
import torch

from deeprm import tasks
from deeprm.rm import RewardMachine, RMError
from deeprm.rm.library import task_rms, three_buttons_global, three_buttons_local
from deeprm.rm.tensor import TensorRM, bits_to_label, label_to_bits, labels_to_tensor


def library_rms() -> list[tuple[str, RewardMachine, tuple[str, ...]]]:
    """(name, rm, team alphabet) for every library RM."""
    cases = []
    for task, sizes in (("three-buttons", [3]), ("rendezvous", range(2, 11))):
        for n in sizes:
            global_rm, local_rms = task_rms(task, n)
            team = tasks.team_propositions(task, n)
            cases.append((f"{task}-{n}-global", global_rm, team))
            for i in sorted({0, n - 1}):
                cases.append((f"{task}-{n}-agent{i}", local_rms[i], team))
    return cases


CASES = library_rms()


@pytest.fixture(autouse=True)
def _one_thread():
    """These ops are tiny: with several intra-op threads on a busy machine they can be 100x
    slower. The previous setting is restored after each test."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def random_labels(n_bits: int, batch: int, gen: torch.Generator) -> torch.Tensor:
    """Sparse random labels, singletons and empty labels (the interesting cases)."""
    weights = 1 << torch.arange(n_bits)
    sparse = ((torch.rand(batch, n_bits, generator=gen) < 0.12).long() * weights).sum(-1)
    single = weights[torch.randint(n_bits, (batch,), generator=gen)]
    pick = torch.randint(3, (batch,), generator=gen)
    return torch.where(pick == 0, sparse, torch.where(pick == 1, single, torch.zeros_like(single)))


def methods(rm: RewardMachine, alphabet: tuple[str, ...]) -> list[str]:
    small = (1 << len(rm.propositions)) * rm.n_states <= 1 << 20
    return ["table", "edges"] if small else ["edges"]


@pytest.mark.parametrize(("name", "rm", "team"), CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("own_alphabet", [True, False], ids=["own", "team"])
def test_tensor_rm_matches_python(
    name: str, rm: RewardMachine, team: tuple[str, ...], own_alphabet: bool
) -> None:
    alphabet = rm.propositions if own_alphabet else team
    gen = torch.Generator().manual_seed(len(name))
    batch = 300
    u = torch.randint(rm.n_states, (batch,), generator=gen)
    labels = random_labels(len(alphabet), batch, gen)
    py_labels = [bits_to_label(int(b), alphabet) for b in labels]
    expected = [
        rm.index(rm.delta_u(rm.states[int(s)], lab)) for s, lab in zip(u, py_labels, strict=True)
    ]
    expected_seq = [
        rm.index(rm.step(rm.states[int(s)], [p for p in alphabet if p in lab], True)[0])
        for s, lab in zip(u, py_labels, strict=True)
    ]
    for method in methods(rm, alphabet):
        trm = TensorRM(rm, alphabet, method=method)
        assert trm.method == method
        u_next, r = trm.step(u, labels)
        assert u_next.tolist() == expected, method
        assert r.tolist() == [
            float(rm.delta_r(rm.states[int(a)], rm.states[b]))
            for a, b in zip(u, expected, strict=True)
        ]
        all_next, all_r = trm.step_all(labels)
        assert all_next.shape == all_r.shape == (batch, rm.n_states)
        assert torch.equal(all_next.gather(1, u[:, None]).squeeze(1), u_next)
        assert torch.equal(all_r.gather(1, u[:, None]).squeeze(1), r)
        seq_next, seq_r = trm.step_sequential(u, labels)
        assert seq_next.tolist() == expected_seq, method
        assert torch.equal(seq_r, ((seq_next == trm.uA) & (u != trm.uA)).float())


def test_table_and_edges_agree_on_every_label() -> None:
    rm = three_buttons_global()
    labels = torch.arange(1 << len(rm.propositions))
    table = TensorRM(rm, method="table").step_all(labels)
    edges = TensorRM(rm, method="edges").step_all(labels)
    assert torch.equal(table[0], edges[0]) and torch.equal(table[1], edges[1])
    assert int(table[1].sum()) == 1 << 7  # only u6 -g-> uA is rewarded: half of all labels


def test_auto_method_and_table_limit() -> None:
    small, big = three_buttons_global(), task_rms("rendezvous", 10)[0]
    assert TensorRM(small).method == "table"
    assert TensorRM(big).method == "edges"
    assert TensorRM(small, max_table_entries=16).method == "edges"
    with pytest.raises(RMError, match="dense table needs"):
        TensorRM(big, method="table")


def test_alphabet_mismatch() -> None:
    rm = three_buttons_local(2)  # bg a3br a3lr br
    # 'br' missing from the alphabet: it is always false, so u2 -> uA never fires, and the
    # negation !br in u2 -> u1 always holds.
    trm = TensorRM(rm, alphabet=("x", "bg", "a3br", "a3lr"))
    u = torch.tensor([2, 2, 0])
    labels = labels_to_tensor([{"a3lr"}, {"x"}, {"bg", "x"}], trm.alphabet)
    assert trm.step(u, labels)[0].tolist() == [1, 2, 1]
    with pytest.raises(RMError, match="at most 63"):
        TensorRM(rm, alphabet=tuple(f"p{i}" for i in range(64)))


def test_multi_dimensional_batches_and_final() -> None:
    trm = TensorRM(three_buttons_local(0))
    u = torch.tensor([[1, 2], [3, 0]])
    labels = labels_to_tensor([{"br"}, {"g"}, {"g"}, {"by"}], trm.alphabet).view(2, 2)
    u_next, r = trm.step(u, labels)
    assert u_next.tolist() == [[2, 3], [3, 1]]
    assert r.tolist() == [[0.0, 1.0], [0.0, 0.0]]  # uA -> uA is not rewarded again
    assert trm.step_all(labels)[0].shape == (2, 2, 4)
    assert trm.is_final(u_next).tolist() == [[False, True], [True, False]]


def test_to_device_copies() -> None:
    trm = TensorRM(three_buttons_global())
    moved = trm.to("cpu")
    assert moved is not trm and moved.device == torch.device("cpu")
    labels = torch.arange(256)
    assert torch.equal(moved.step_all(labels)[0], trm.step_all(labels)[0])


def test_bit_helpers() -> None:
    alphabet = tasks.THREE_BUTTONS_PROPS
    assert label_to_bits({"by", "g"}, alphabet) == 1 | 1 << 7
    for bits in itertools.chain(range(8), [255]):
        assert label_to_bits(bits_to_label(bits, alphabet), alphabet) == bits
    with pytest.raises(RMError, match="not in the alphabet"):
        label_to_bits({"zz"}, alphabet)
    with pytest.raises(RMError, match="outside"):
        bits_to_label(256, alphabet)
