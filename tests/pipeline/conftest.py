import pytest
from reflector_scene import SCENE, WALL_SCENE


@pytest.fixture(scope="session")
def reflector_sequence(tmp_path_factory):
    """A 0.5 s simulated sequence (both radars, LiDAR) of three point reflectors."""
    from dreampcd.datasets import Sequence
    from dreampcd.sim import simulate_sequence

    root = tmp_path_factory.mktemp("reflectors")
    (root / "scene.yaml").write_text(SCENE)
    simulate_sequence(root / "seq", root / "scene.yaml", seed=1, seconds=0.5, progress=False)
    return Sequence(root / "seq")


@pytest.fixture(scope="session")
def wall_sequence(tmp_path_factory):
    """The reflectors plus a wall and a box the LiDAR sees, 0.5 s (for LiDAR labels)."""
    from dreampcd.datasets import Sequence
    from dreampcd.sim import simulate_sequence

    root = tmp_path_factory.mktemp("wall")
    (root / "scene.yaml").write_text(WALL_SCENE)
    simulate_sequence(root / "seq", root / "scene.yaml", seed=1, seconds=0.5, progress=False)
    return Sequence(root / "seq")
