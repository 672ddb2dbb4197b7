"""Fakes of the sequence reader protocol and tiny simulated sequences for the evaluation tests."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_sequences(tmp_path_factory):
    """Two 0.5 s simulated sequences (both radars, LiDAR) of three metal reflectors, a wall and
    a box, seeds 1 and 2: ``(train, test)`` folders."""
    import sys

    from dreampcd.sim import simulate_sequence

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pipeline"))
    from reflector_scene import WALL_SCENE as SCENE

    root = tmp_path_factory.mktemp("evaluation_sequences")
    (root / "scene.yaml").write_text(SCENE)
    out = []
    for seed in (1, 2):
        out.append(simulate_sequence(root / f"seq{seed}", root / "scene.yaml", seed=seed,
                                     seconds=0.5, progress=False))
    return tuple(out)

