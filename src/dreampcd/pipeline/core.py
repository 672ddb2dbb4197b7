"""`DreamPCD`: the causal pipeline (single-frame clouds -> NCA; chirps -> SAA; RDM; fusion).

For every frame ``t`` of the horizontal radar, in time order:

1. its single-frame cloud (`dreampcd.dsp.single_frame_point_cloud`) is moved to the world with
   the radar pose at the frame time and pushed into the `NonCoherentAccumulator` (or, without
   NCA, used alone); every point keeps where it was seen from (``origin_x, origin_y,
   origin_z``: the radar's world position at its frame);
2. every vertical-radar frame that started at or before ``t`` is pushed into the synthetic
   aperture (`SyntheticApertureStage`), and the image so far is thresholded into the SAA cloud;
3. the RDM network gives every accumulated NCA point a clean probability, using the SAA cloud as
   neighbourhood evidence; weights trained to classify SAA points too
   (`dreampcd.rdm.FeatureConfig.classify_saa`) score every SAA point in the same pass. The
   temporal fusion filters each world voxel's NCA probability over frames. Above
   ``rdm_points_per_frame`` NCA points the network scores a uniform random sample of them, and
   of the SAA points at the same fraction, and every point gets its voxel's fused score;
4. the output is the NCA points whose fused probability reaches the threshold (without an SAA
   cloud, ``rdm_threshold_without_saa`` when set), plus SAA points
   chosen by ``saa_points``: by default (``"network"``) those the network scores at or above the
   threshold, as in the paper (weights that do not score SAA points: outlier removal, as below);
   ``"outliers"``: those that survive statistical outlier removal; ``"confirmed"``: those within
   ``saa_confirm_radius_m`` of a clean NCA point. With ``line_of_sight`` the NCA points that lie
   behind a wall of confident points, seen from where they were detected, are left out
   (`dreampcd.pipeline.occlusion`: multipath mirror images). With ``saa_height_clamp`` the
   output's NCA points are moved vertically into the height span of its SAA points. Without
   RDM, statistical outlier removal of the NCA cloud replaces steps 3 and 4 for the NCA points;
   the SAA points are treated alike.

Only data up to ``t`` is used (poses come from the sequence's trajectory, read at the frame times).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from dreampcd.dsp import single_frame_point_cloud
from dreampcd.errors import ConfigError
from dreampcd.nca import NonCoherentAccumulator
from dreampcd.nca.doppler import with_doppler_residual
from dreampcd.pipeline.config import PipelineConfig
from dreampcd.pipeline.occlusion import behind_walls
from dreampcd.pipeline.outliers import statistical_outlier_mask
from dreampcd.pointcloud import PointCloud
from dreampcd.saa import SyntheticApertureStage, VoxelGrid, default_saa_bounds

SOURCE_NCA = 0.0
SOURCE_SAA = 1.0
# every accumulated point's origin: the world position of the radar at its frame, m
ORIGIN_ATTRIBUTES = ("origin_x", "origin_y", "origin_z")


@dataclass
class PipelineFrame:
    """What the pipeline knows at one horizontal-radar frame.

    output: the reconstruction (world frame): NCA points (``source`` 0, with every NCA
    attribute and ``probability``) and the chosen SAA points (``source`` 1, ``intensity``,
    ``probability``: NaN unless the network scored them).
    nca: the accumulated NCA cloud with ``probability`` for every point (NaN without RDM).
    saa: the SAA cloud so far (None without SAA), with ``probability`` when the RDM weights
    score SAA points. timings_ms: time spent per stage.
    """

    frame_number: int
    time_s: float
    output: PointCloud
    nca: PointCloud
    saa: PointCloud | None
    timings_ms: dict[str, float] = field(default_factory=dict)


class _Timer:
    def __init__(self) -> None:
        self.ms: dict[str, float] = {}

    def __call__(self, name: str):
        timer = self

        class _Span:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                timer.ms[name] = timer.ms.get(name, 0.0) + 1e3 * (time.perf_counter() - self.t0)

        return _Span()


class DreamPCD:
    """The causal DREAM-PCD pipeline; ``DreamPCD(config).run(sequence)`` yields `PipelineFrame`s.

    sequence: any reader of the sequence protocol (`dreampcd.datasets.Sequence`,
    `ColoRadarRun`); a sequence without the vertical radar runs without SAA.
    denoiser: an `dreampcd.rdm.Denoiser` (default: loaded from ``config.weights`` or the shipped
    weights).
    """

    def __init__(self, config: PipelineConfig | None = None, denoiser=None) -> None:
        self.config = config or PipelineConfig()
        self._denoiser = denoiser

    @property
    def denoiser(self):
        if self._denoiser is None:
            from dreampcd.rdm import Denoiser

            self._denoiser = Denoiser.load(self.config.weights, device=self.config.device)
        return self._denoiser

    # ------------------------------------------------------------------ setup
    def _accumulator(self) -> NonCoherentAccumulator:
        cfg = self.config
        window = cfg.nca_window_frames if cfg.uses("nca") else 1
        return NonCoherentAccumulator(window_frames=window, max_points=cfg.nca_max_points,
                                      seed=cfg.seed)

    def saa_stage(self, sequence) -> SyntheticApertureStage | None:
        """The SAA stage for ``sequence`` (None without SAA or without a vertical radar)."""
        cfg = self.config
        if not cfg.uses("saa") or cfg.vertical_sensor not in sequence.sensors:
            return None
        trajectory = sequence.sensor_trajectory(cfg.vertical_sensor)
        bounds = cfg.saa_bounds or default_saa_bounds(trajectory, cfg.saa_max_range_m,
                                                      cfg.saa_heights)
        grid = VoxelGrid(tuple(bounds), cfg.saa_voxel_m)
        return SyntheticApertureStage(
            sequence.radar_config(cfg.vertical_sensor), trajectory, grid,
            max_range_m=cfg.saa_max_range_m, threshold=cfg.saa_threshold, step_m=cfg.saa_step_m,
            oversample=cfg.saa_oversample, device=cfg.device, local_max=cfg.saa_local_max,
            fov_deg=cfg.saa_fov_deg)

    def _fusion(self):
        cfg = self.config
        if not cfg.uses("rdm") or not cfg.fusion:
            return None
        from dreampcd.rdm import TemporalFusion

        return TemporalFusion(voxel_size=cfg.fusion_voxel_m)

    # ------------------------------------------------------------------ run
    def run(self, sequence, stop: int | None = None) -> Iterator[PipelineFrame]:
        """Yield the reconstruction at every horizontal frame ``N < stop`` (all by default)."""
        return PipelineRun(self, sequence).frames(stop)

    def _denoise(self, nca: PointCloud, saa: PointCloud | None, fusion, saa_fusion, t: float,
                 timer, number: int) -> tuple[PointCloud, PointCloud, PointCloud | None]:
        """``(output, nca, saa)``: the output cloud, and the NCA (and, with weights that score
        SAA points, the SAA) cloud with every point's ``probability``. ``fusion`` and
        ``saa_fusion``: the `TemporalFusion` of the NCA and of the SAA points (None without)."""
        cfg = self.config
        if not cfg.uses("rdm"):
            with timer("outlier_removal"):
                keep = statistical_outlier_mask(nca.xyz, cfg.outlier_neighbours,
                                                cfg.outlier_std_ratio)
                nca = nca.with_attributes(probability=np.where(keep, 1.0, 0.0))
                output = output_cloud(nca, saa, 0.5, "outliers", cfg)
            return output, nca, saa
        budget = cfg.rdm_points_per_frame
        if fusion is not None and budget and len(nca) > budget:
            # real time at the NCA cap: a uniform random sample of the NCA points per frame and
            # of the scored SAA points at the same fraction, so that the network's tiles hold
            # both in the proportions of scoring everything; each fused per voxel over frames
            rng = np.random.default_rng([cfg.seed, number])
            chosen = rng.choice(len(nca), budget, replace=False)
            saa_rows = (rng.choice(len(saa), -(-budget * len(saa) // len(nca)), replace=False)
                        if saa is not None and len(saa) else None)
            with timer("rdm"):
                sampled, saa_sampled = self.denoiser.predict_points(nca.select(chosen), saa,
                                                                    saa_rows=saa_rows)
            with timer("fusion"):
                fusion.update(nca.xyz[chosen], sampled, t)
                probability = fusion.query(nca.xyz)  # NaN in voxels not scored yet
                saa_probability = None  # no SAA point, or weights that score NCA points only
                if saa_rows is not None and saa_sampled is not None:
                    saa_fusion.update(saa.xyz[saa_rows], saa_sampled, t)
                    saa_probability = saa_fusion.query(saa.xyz)
        else:
            with timer("rdm"):
                probability, saa_probability = self.denoiser.predict_points(nca, saa)
            if fusion is not None:
                with timer("fusion"):
                    probability = fusion.update(nca, probability, t)
                    if budget and saa_probability is not None:  # for frames above the
                        # budget; below it the output uses this frame's unfused SAA scores
                        saa_fusion.update(saa.xyz, saa_probability, t)
        nca = nca.with_attributes(probability=probability)
        if saa_probability is not None:
            saa = saa.with_attributes(probability=saa_probability)
        with timer("output"):
            threshold = (cfg.rdm_threshold if saa is not None or cfg.rdm_threshold_without_saa
                         is None else cfg.rdm_threshold_without_saa)
            output = output_cloud(nca, saa, threshold, cfg.saa_points, cfg)
        return output, nca, saa


class PipelineRun:
    """One pass of a `DreamPCD` over a sequence, with the state a restart needs.

    ``frames(stop)`` processes the horizontal frames after the last one done; `state_dict` /
    `load_state_dict` save and restore everything (accumulator, synthetic aperture, fusion, the
    last frames consumed), so an interrupted job continues exactly where its checkpoint was.
    """

    def __init__(self, pipeline: DreamPCD, sequence) -> None:
        cfg = pipeline.config
        if cfg.horizontal_sensor not in sequence.sensors:
            raise ConfigError(f"{sequence.path}: no {cfg.horizontal_sensor!r} radar; the "
                              f"sequence has {sequence.sensors}")
        self.pipeline = pipeline
        self.sequence = sequence
        self.radar = sequence.radar_config(cfg.horizontal_sensor)
        self.trajectory = sequence.sensor_trajectory(cfg.horizontal_sensor)
        self.accumulator = pipeline._accumulator()
        self.saa = pipeline.saa_stage(sequence)
        self.fusion = pipeline._fusion()
        self.saa_fusion = pipeline._fusion() if self.saa is not None else None
        self.last_frame = 0  # horizontal frames <= this are done
        self.last_vertical = 0  # vertical frames <= this are in the aperture

    def frames(self, stop: int | None = None) -> Iterator[PipelineFrame]:
        cfg = self.pipeline.config
        seq = self.sequence
        vertical = (seq.iter_cubes(cfg.vertical_sensor, self.last_vertical + 1)
                    if self.saa is not None else iter(()))
        pending = next(vertical, None)
        for number, t, cube in seq.iter_cubes(cfg.horizontal_sensor, self.last_frame + 1, stop):
            timer = _Timer()
            with timer("single_frame"):
                frame_cloud = with_doppler_residual(
                    single_frame_point_cloud(cube, self.radar, cfg.point_cloud),
                    self.trajectory, t)
            with timer("nca"):
                pose = self.trajectory.at(t, clamp=True)
                self.accumulator.push(_with_origin(frame_cloud, pose), pose, t, number)
                nca = self.accumulator.cloud()
            saa_cloud = None
            if self.saa is not None:
                with timer("saa_update"):
                    while pending is not None and pending[1] <= t:
                        self.saa.push(pending[1], pending[2])
                        self.last_vertical = pending[0]
                        pending = next(vertical, None)
                    self.saa.flush()
                with timer("saa_points"):
                    saa_cloud = self.saa.cloud()
            output, nca, saa_cloud = self.pipeline._denoise(nca, saa_cloud, self.fusion,
                                                            self.saa_fusion, t, timer, number)
            self.last_frame = number
            yield PipelineFrame(number, t, output, nca, saa_cloud, timer.ms)

    def state_dict(self) -> dict:
        """Everything needed to continue: a dict of the stages' states (picklable)."""
        return {"last_frame": self.last_frame, "last_vertical": self.last_vertical,
                "nca": self.accumulator.state_dict(),
                "saa": self.saa.state_dict() if self.saa is not None else None,
                "fusion": self.fusion.state_dict() if self.fusion is not None else None,
                "saa_fusion": (self.saa_fusion.state_dict() if self.saa_fusion is not None
                               else None)}

    def load_state_dict(self, state: dict) -> None:
        self.accumulator.load_state_dict(state["nca"])
        if (self.saa is None) != (state["saa"] is None) or \
                (self.fusion is None) != (state["fusion"] is None):
            raise ConfigError("the saved pipeline state was made with other stages switched on")
        if self.saa is not None:
            self.saa.load_state_dict(state["saa"])
        if self.fusion is not None:
            self.fusion.load_state_dict(state["fusion"])
        if self.saa_fusion is not None and state.get("saa_fusion") is not None:
            self.saa_fusion.load_state_dict(state["saa_fusion"])
        self.last_frame = int(state["last_frame"])
        self.last_vertical = int(state["last_vertical"])


def _with_origin(cloud: PointCloud, pose) -> PointCloud:
    """``cloud`` with the world position of the radar (``pose.translation``) as its attributes
    ``origin_x, origin_y, origin_z`` (m): where each accumulated point was seen from."""
    origin = np.asarray(pose.translation, np.float32).reshape(3)
    return cloud.with_attributes(**{name: np.full(len(cloud), v, np.float32)
                                    for name, v in zip(ORIGIN_ATTRIBUTES, origin, strict=True)})


def output_cloud(nca: PointCloud, saa: PointCloud | None, threshold: float, saa_points: str,
                 config: PipelineConfig) -> PointCloud:
    """The pipeline's output rule: the NCA points whose ``probability`` (NaN = not scored
    yet) reaches ``threshold`` (``source`` 0), plus SAA points (``source`` 1) chosen by
    ``saa_points`` (see `PipelineConfig.saa_points`): ``"network"``, those whose own
    ``probability`` reaches ``threshold`` (an SAA cloud without that attribute, i.e. weights
    that do not score SAA points, is treated as ``"outliers"``); ``"outliers"``, those that
    survive statistical outlier removal (``config.outlier_*``); ``"confirmed"``, those within
    ``config.saa_confirm_radius_m`` of a kept NCA point. With ``config.line_of_sight`` (and
    RDM) the NCA points behind a wall of confident points are left out (`_line_of_sight`);
    with ``config.fill_threshold`` (and RDM and an SAA cloud) NCA points down to that
    probability fill the empty regions of the output (`_holes`); with
    ``config.saa_height_clamp`` the kept NCA points' heights are clipped into the span of the
    kept SAA points (the horizontal radar's elevation is coarse)."""
    fill = config.fill_threshold if config.uses("rdm") and saa is not None else None
    fill = fill if fill is not None and fill < threshold else None
    clean = nca.select(np.nan_to_num(nca["probability"], nan=0.0)
                       >= (threshold if fill is None else fill))
    if config.line_of_sight and config.uses("rdm") and len(clean):
        clean = clean.select(~_line_of_sight(clean, saa, config.line_of_sight_confidence))
    candidates = None
    if fill is not None:
        low = clean["probability"] < threshold
        candidates, clean = clean.select(low), clean.select(~low)
    kept_saa = None
    if saa is not None and len(saa):
        if saa_points == "network" and "probability" in saa:
            kept_saa = _saa_part(saa.select(saa["probability"] >= threshold))
        elif saa_points in ("network", "outliers"):
            keep = statistical_outlier_mask(saa.xyz, config.outlier_neighbours,
                                            config.outlier_std_ratio)
            kept_saa = _saa_part(saa.select(keep))
        elif len(clean) and config.saa_confirm_radius_m > 0:
            dist, _ = cKDTree(clean.xyz).query(saa.xyz, k=1,
                                               distance_upper_bound=config.saa_confirm_radius_m)
            kept_saa = _saa_part(saa.select(np.isfinite(dist)))
    if candidates is not None and len(candidates):
        clean = PointCloud.concatenate([clean, _holes(candidates, clean, kept_saa, config)])
    if config.saa_height_clamp and kept_saa is not None and len(kept_saa) and len(clean):
        xyz = clean.xyz.copy()
        xyz[:, 2] = np.clip(xyz[:, 2], kept_saa.xyz[:, 2].min(), kept_saa.xyz[:, 2].max())
        clean = PointCloud(xyz, clean.attributes, clean.frame)
    parts = [clean.with_attributes(source=SOURCE_NCA)]
    if kept_saa is not None:
        parts.append(kept_saa)
    return PointCloud.concatenate(parts)


def _holes(candidates: PointCloud, clean: PointCloud, kept_saa: PointCloud | None,
           config: PipelineConfig) -> PointCloud:
    """The hole-filling ``candidates`` (NCA points between ``config.fill_threshold`` and the
    threshold) detected within ``config.fill_max_range_m`` that have no point of the output
    (``clean`` and ``kept_saa``) within ``config.fill_radius_m``."""
    origins = _origins(candidates, "fill_threshold")
    near = np.linalg.norm(candidates.xyz - origins, axis=1) <= config.fill_max_range_m
    kept = [c.xyz for c in (clean, kept_saa) if c is not None and len(c)]
    if kept:
        dist, _ = cKDTree(np.concatenate(kept)).query(candidates.xyz, k=1,
                                                      distance_upper_bound=config.fill_radius_m)
        near &= ~np.isfinite(dist)
    return candidates.select(near)


def _origins(cloud: PointCloud, setting: str) -> np.ndarray:
    """float (N, 3): where each NCA point of ``cloud`` was detected; ``setting`` names the
    option that needs them, for the error."""
    missing = [a for a in ORIGIN_ATTRIBUTES if a not in cloud]
    if missing:
        raise ConfigError(f"{setting} needs the NCA points' {missing} (DreamPCD sets them)")
    return np.stack([cloud[a] for a in ORIGIN_ATTRIBUTES], axis=1)


def _line_of_sight(clean: PointCloud, saa: PointCloud | None, confidence: float) -> np.ndarray:
    """bool: which ``clean`` NCA points lie behind a wall made of the NCA and (scored) SAA
    points whose probability reaches ``confidence``, seen from their origins."""
    surface = [clean.xyz[clean["probability"] >= confidence]]
    if saa is not None and "probability" in saa:
        surface.append(saa.xyz[saa["probability"] >= confidence])
    origins = _origins(clean, "line_of_sight")
    return behind_walls(clean.xyz, origins, np.concatenate(surface))


def _saa_part(saa: PointCloud) -> PointCloud:
    probability = saa["probability"] if "probability" in saa else np.nan
    return PointCloud(saa.xyz, {"intensity": saa["intensity"]}, "world").with_attributes(
        source=SOURCE_SAA, probability=probability)
