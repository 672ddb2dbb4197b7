import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    """Back-projection tests run on one torch thread (fast and steady on a shared 2-core CPU)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
