import pytest
from reflector_scene import SCENE, WALL_SCENE


def _simulate(tmp_path_factory, name: str, scene: str):
    """A 0.5 s simulated sequence (both radars, LiDAR) of ``scene``, seed 1."""
    from dreampcd.datasets import Sequence
    from dreampcd.sim import simulate_sequence

    root = tmp_path_factory.mktemp(name)
    (root / "scene.yaml").write_text(scene)
    simulate_sequence(root / "seq", root / "scene.yaml", seed=1, seconds=0.5, progress=False)
    return Sequence(root / "seq")


@pytest.fixture(scope="session")
def reflector_sequence(tmp_path_factory):
    """Three point reflectors (no surface the LiDAR sees)."""
    return _simulate(tmp_path_factory, "reflectors", SCENE)


@pytest.fixture(scope="session")
def wall_sequence(tmp_path_factory):
    """The reflectors plus a wall and a box the LiDAR sees (for LiDAR labels)."""
    return _simulate(tmp_path_factory, "wall", WALL_SCENE)
