"""The work behind ``dreampcd pcd``: one single-frame point cloud per frame of a raw capture.

Outputs, chosen by the suffix of ``out``:

- ``.ply``: one binary PLY per frame, ``<stem>_<frame>.ply`` beside ``out`` (all attributes);
- ``.bin``: one RadarEyes 10-column float32 file per frame, ``<stem>_<frame>.bin`` beside
  ``out`` (angles in degrees, label 0);
- ``.csv``: one file ``out``, a header row, then one row per point with a ``frame`` column.

``<frame>`` is the capture's frame number (``frame_N.bin`` numbers for RadarEyes/ColoRadar
folders, ``0..n-1`` for continuous captures and the built-in example). Every file is written
atomically; with ``skip_existing`` frames whose file already exists are not recomputed (resume).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from dreampcd._io import read_yaml
from dreampcd.dsp.pointcloud import PointCloudOptions, single_frame_point_cloud
from dreampcd.errors import ConfigError, FormatError
from dreampcd.pointcloud import PointCloud

OUTPUT_SUFFIXES = (".ply", ".csv", ".bin")


def load_options(path: str | os.PathLike | None = None, **overrides) -> PointCloudOptions:
    """`PointCloudOptions` from an optional YAML mapping of its fields, then ``overrides``
    (``None`` values are ignored). Errors name the file and the key."""
    data: dict = {}
    source = "command-line options"
    if path is not None:
        source = str(path)
        loaded = read_yaml(path, "point-cloud options") or {}
        if not isinstance(loaded, dict):
            raise ConfigError(f"{path}: expected a mapping of point-cloud options, got "
                              f"{type(loaded).__name__}")
        data.update(loaded)
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return PointCloudOptions.model_validate(data)
    except ValidationError as exc:
        problems = [f"key {'.'.join(str(p) for p in e['loc']) or '(options)'!r}: {e['msg']}"
                    for e in exc.errors()]
        raise ConfigError(f"{source}: invalid point-cloud options: " + "; ".join(problems)
                          ) from None


def parse_frames(text: str | None) -> tuple[int | None, int | None]:
    """``START:STOP`` (frame numbers, START included, STOP excluded, either may be empty) or a
    single frame number ``N``."""
    if text is None or text.strip() in ("", ":"):
        return None, None
    try:
        if ":" not in text:
            n = int(text)
            return n, n + 1
        start, stop = text.split(":", 1)
        return (int(start) if start.strip() else None, int(stop) if stop.strip() else None)
    except ValueError:
        raise ConfigError(f"--frames {text!r}: expected START:STOP with integer frame numbers "
                          f"(either may be empty) or one frame number") from None


def output_path(out: Path, frame_number: int) -> Path:
    """The per-frame file for ``.ply`` / ``.bin`` outputs: ``<stem>_<frame><suffix>``."""
    return out.with_name(f"{out.stem}_{int(frame_number)}{out.suffix}")


@dataclass
class PcdSummary:
    """What `run_pcd` did: per processed frame its number, point count and file."""

    out: Path
    frame_numbers: list[int] = field(default_factory=list)
    points: list[int] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    seconds: float = 0.0


def run_pcd(capture, out: str | os.PathLike, options: PointCloudOptions | None = None,
            frames: tuple[int | None, int | None] = (None, None), skip_existing: bool = False,
            progress: bool = True, console=None) -> PcdSummary:
    """Point clouds for the frames of ``capture`` (a reader's capture or the example capture:
    ``len()``, ``[i]`` -> complex64 cube, ``config``, optional ``frame_numbers``)."""
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise FormatError(f"--out {out}: unknown suffix {out.suffix!r}; use .ply, .csv or .bin")
    options = options or PointCloudOptions()
    numbers = np.asarray(getattr(capture, "frame_numbers", np.arange(len(capture))), np.int64)
    start, stop = frames
    chosen = np.flatnonzero((numbers >= (start if start is not None else numbers.min(initial=0)))
                            & (numbers < (stop if stop is not None else np.iinfo(np.int64).max)))
    if len(numbers) and not len(chosen):
        raise ConfigError(f"--frames {start}:{stop} selects none of the capture's frames "
                          f"({int(numbers.min())}..{int(numbers.max())})")
    summary = PcdSummary(out)
    t0 = time.perf_counter()
    clouds: list[PointCloud] = []
    frame_column: list[np.ndarray] = []

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = (*Progress.get_default_columns()[:1], BarColumn(), MofNCompleteColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, disable=not progress or len(chosen) < 2,
                  transient=True) as bar:
        task = bar.add_task("point clouds", total=len(chosen))
        for position in chosen:
            number = int(numbers[position])
            target = output_path(out, number) if suffix != ".csv" else out
            if suffix != ".csv" and skip_existing and target.exists():
                summary.skipped.append(number)
                bar.advance(task)
                continue
            cloud = single_frame_point_cloud(capture[int(position)], capture.config, options)
            if suffix == ".ply":
                cloud.save_ply(target)
            elif suffix == ".bin":
                cloud.save_radareyes(target, "azi")
            else:
                clouds.append(cloud)
                frame_column.append(np.full(len(cloud), number, np.float32))
            summary.frame_numbers.append(number)
            summary.points.append(len(cloud))
            summary.files.append(target)
            bar.advance(task)
    if suffix == ".csv":
        joined = PointCloud.concatenate(clouds, frame="radar") if clouds else PointCloud.empty(
            ("doppler", "range", "snr", "snr_angle", "azimuth", "elevation"))
        frame_values = np.concatenate(frame_column) if frame_column else np.zeros(0, np.float32)
        joined.save_csv(out, extra={"frame": frame_values.astype(np.int64)})
    summary.seconds = time.perf_counter() - t0
    return summary
