import os

import pytest
import torch

from deeprm.envs.named import get_map

# one torch thread per pytest-xdist worker (they share the cores), else two
THREADS = 1 if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1 else 2


@pytest.fixture(autouse=True)
def _threads():
    torch.set_num_threads(THREADS)


@pytest.fixture(scope="session")
def three_buttons():
    return get_map("three-buttons")


@pytest.fixture(scope="session")
def rendezvous2():
    return get_map("rendezvous")


@pytest.fixture(scope="session")
def rendezvous10():
    return get_map("rendezvous-10")
