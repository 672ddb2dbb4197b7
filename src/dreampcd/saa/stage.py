"""`SyntheticApertureStage`: incremental SAA of one radar for a causal pipeline (batched pushes)."""

from __future__ import annotations

import numpy as np

from dreampcd.geometry import Trajectory
from dreampcd.pointcloud import PointCloud
from dreampcd.radar import RadarConfig
from dreampcd.saa.backprojection import BackProjector
from dreampcd.saa.fov import FieldOfView
from dreampcd.saa.grid import VoxelGrid
from dreampcd.saa.points import ThresholdOptions, image_to_points
from dreampcd.saa.range_compression import RangeAxis, range_compress
from dreampcd.saa.resampling import DistanceResampler, chirp_times


def default_saa_bounds(trajectory: Trajectory, max_range_m: float, z_range=(-0.2, 2.5)
                       ) -> tuple[float, float, float, float, float, float]:
    """The sensor path's xy bounding box grown by ``max_range_m``, and a room-height z span."""
    lo = trajectory.positions[:, :2].min(axis=0) - max_range_m
    hi = trajectory.positions[:, :2].max(axis=0) + max_range_m
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]), *map(float, z_range))


class SyntheticApertureStage:
    """Incremental SAA of one radar: push each frame's cube as it arrives, read points any time.

    config: the (vertical) radar. trajectory: its ``world_T_sensor``. grid: world voxel grid.
    threshold: fraction of the image maximum above which voxels become points.
    local_max: keep only voxels that are the maximum of their 3x3x3 neighbourhood (off by
    default: the paper thresholds the voxels, and on a 0.1-0.2 m grid the local-maximum rule
    keeps a handful of isolated peaks of each surface instead of the surface).
    fov_deg: half-angles (azimuth, elevation) of the field-of-view mask in the board frame
    (None: `FieldOfView`'s, the 6 dB beam).
    """

    def __init__(self, config: RadarConfig, trajectory: Trajectory, grid: VoxelGrid,
                 max_range_m: float = 4.0, threshold: float = 0.35, step_m: float | None = None,
                 oversample: int = 4, device: str = "cpu", local_max: bool = False,
                 fov_deg: tuple[float, float] | None = None) -> None:
        self.config = config
        self.grid = grid
        self.oversample = int(oversample)
        self.axis = RangeAxis.from_config(config, self.oversample)
        self.resampler = DistanceResampler(config, trajectory, step_m=step_m)
        fov = FieldOfView(*(fov_deg or ()), max_range_m=max_range_m)
        self.projector = BackProjector(grid, self.axis, fov, device=device)
        self.threshold = ThresholdOptions(method="relative", threshold=threshold,
                                          local_max=local_max)
        self.frames = 0
        self._pending: list = []

    def push(self, frame_start_s: float, cube: np.ndarray) -> int:
        """Add one frame (complex64 cube ``(loop, tx, rx, sample)``); returns the number of
        aperture positions it completed. Positions are back-projected in batches (at the next
        `flush` or `cloud`), which costs far less than one position at a time."""
        profiles, _ = range_compress(cube, self.config, self.oversample)
        batch = self.resampler.push(chirp_times(frame_start_s, self.config), profiles)
        if len(batch):
            self._pending.append(batch)
        self.frames += 1
        return len(batch)

    def flush(self) -> None:
        """Back-project every aperture position pushed so far."""
        if not self._pending:
            return
        parts = self._pending
        self._pending = []
        self.projector.push(*(np.concatenate([getattr(b, name) for b in parts])
                              for name in ("profiles", "tx_positions", "rx_positions",
                                           "sensor_rotations", "sensor_positions")))

    def cloud(self) -> PointCloud:
        """The thresholded image so far (world frame, ``intensity`` 0..1, ``label`` 0)."""
        self.flush()
        if self.projector.n_positions == 0:
            return PointCloud.empty(("intensity", "label"), frame="world")
        return image_to_points(self.projector.image(), self.grid, self.projector.counts(),
                               self.threshold)

    def state_dict(self) -> dict[str, np.ndarray]:
        self.flush()
        state = {f"projector_{k}": v for k, v in self.projector.state_dict().items()}
        state.update({f"resampler_{k}": v for k, v in self.resampler.state_dict().items()})
        state["frames"] = np.array(self.frames)
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.projector.load_state_dict({k[len("projector_"):]: v for k, v in state.items()
                                        if k.startswith("projector_")})
        self.resampler.load_state_dict({k[len("resampler_"):]: v for k, v in state.items()
                                        if k.startswith("resampler_")})
        self.frames = int(state["frames"])
