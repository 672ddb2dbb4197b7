"""The work behind the ``dreampcd label``, ``train`` and ``denoise`` commands."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dreampcd.errors import FormatError
from dreampcd.pointcloud import RADAREYES_AZI_COLUMNS, PointCloud

DENOISED_BIN_COLUMNS = (*RADAREYES_AZI_COLUMNS, "probability", "clean")


def load_cloud(path: str | os.PathLike, layout: str) -> PointCloud:
    """A cloud from ``.bin`` (RadarEyes ``layout``, world frame), ``.ply`` or ``.csv``."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such point-cloud file")
    if path.suffix.lower() == ".bin":
        return PointCloud.load_radareyes(path, layout)  # type: ignore[arg-type]
    return PointCloud.load(path)


def save_denoised(cloud: PointCloud, path: str | os.PathLike) -> None:
    """Write a scored cloud; ``.bin`` is raw little-endian float32 with the 12 columns of
    :data:`DENOISED_BIN_COLUMNS` (the RadarEyes azi layout, angles in degrees, then probability
    and clean); ``.csv``/``.ply`` keep every attribute."""
    from dreampcd._io import atomic_path

    path = Path(path)
    if path.suffix.lower() != ".bin":
        cloud.save(path)
        return
    out = np.zeros((len(cloud), len(DENOISED_BIN_COLUMNS)), np.float32)
    for i, name in enumerate(DENOISED_BIN_COLUMNS):
        if name in ("x", "y", "z"):
            out[:, i] = cloud.xyz[:, "xyz".index(name)]
        elif name in cloud:
            v = cloud[name]
            out[:, i] = np.degrees(v) if name in ("azimuth", "elevation") else v
    with atomic_path(path) as tmp:
        tmp.write_bytes(out.astype("<f4").tobytes())


def denoise_file(nca_file: str | os.PathLike, out: str | os.PathLike,
                 saa_file: str | os.PathLike | None = None,
                 weights: str | os.PathLike | None = None, threshold: float = 0.5,
                 passes: int = 1, device: str | None = None) -> dict[str, int]:
    """Score every point of an NCA cloud file and write it with ``probability`` and ``clean``."""
    from dreampcd.rdm.inference import Denoiser

    if not 0.0 <= threshold <= 1.0:
        raise FormatError(f"--threshold must lie in [0, 1], got {threshold}")
    nca = load_cloud(nca_file, "azi")
    saa = load_cloud(saa_file, "ele") if saa_file is not None else None
    denoiser = Denoiser.load(weights, device=device, passes=passes)
    prob = denoiser.predict(nca, saa)
    clean = (prob >= threshold).astype(np.float32)
    save_denoised(nca.with_attributes(probability=prob, clean=clean), out)
    return {"points": len(nca), "clean": int(clean.sum())}


def train_from_folders(data: Sequence[str | os.PathLike], val: Sequence[str | os.PathLike],
                       out: str | os.PathLike, val_frames: int = 1, use_saa: bool = True,
                       classify_saa: bool = False, resume: bool = False, progress: bool = True,
                       **train_options) -> dict:
    """Load labelled accumulated clouds from sequence folders and run :func:`train`.

    Training uses every accumulated frame of the ``data`` folders; validation the last
    ``val_frames`` frames of each ``val`` folder. ``train_options`` are
    :class:`~dreampcd.rdm.train.TrainConfig` fields.
    """
    from dreampcd.rdm.data import load_labelled_clouds
    from dreampcd.rdm.features import FeatureConfig
    from dreampcd.rdm.train import TrainConfig, train

    if not data:
        raise FormatError("give at least one --data folder")
    train_clouds = [c for d in data for c in load_labelled_clouds(d)]
    val_clouds = [c for d in val for c in load_labelled_clouds(d, last=val_frames)]
    config = TrainConfig(**train_options)
    return train(train_clouds, val_clouds, out, config,
                 feature_config=FeatureConfig(use_saa, classify_saa=classify_saa),
                 resume=resume, progress=progress)
