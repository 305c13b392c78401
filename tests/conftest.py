import pytest
import torch

from deeprm.envs.named import get_map


@pytest.fixture(autouse=True)
def _threads():
    torch.set_num_threads(2)


@pytest.fixture(scope="session")
def three_buttons():
    return get_map("three-buttons")


@pytest.fixture(scope="session")
def rendezvous2():
    return get_map("rendezvous")


@pytest.fixture(scope="session")
def rendezvous10():
    return get_map("rendezvous-10")
