"""`PipelineConfig`: every setting of the causal DREAM-PCD pipeline, loadable from YAML."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dreampcd._io import read_yaml
from dreampcd.dsp import PointCloudOptions
from dreampcd.errors import ConfigError

Stage = Literal["nca", "saa", "rdm"]


class PipelineConfig(BaseModel):
    """Settings of `DreamPCD`. Ablations switch a stage off with ``without``:

    - ``nca``: no accumulation over frames; each output uses the current frame only.
    - ``saa``: the vertical radar is not used (no coherent cloud, the network sees no SAA
      evidence).
    - ``rdm``: the network and the temporal fusion are replaced by statistical outlier removal
      (``outlier_neighbours``, ``outlier_std_ratio``), as in the paper's ablation.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    without: tuple[Stage, ...] = Field((), description="Stages switched off (ablation).")
    horizontal_sensor: str = Field("1843_azi", description="Radar folder used for NCA.")
    vertical_sensor: str = Field("1843_ele", description="Radar folder used for SAA.")
    point_cloud: PointCloudOptions = Field(default_factory=PointCloudOptions,
                                           description="Single-frame point cloud settings.")
    # NCA
    nca_window_frames: int | None = Field(None, ge=1, description="Accumulate only the last N "
                                          "frames (None: every frame so far).")
    nca_max_points: int | None = Field(20000, ge=1, description="Cap on accumulated points "
                                       "(seeded random subsampling, as in RadarEyes).")
    # SAA
    saa_voxel_m: float = Field(0.1, gt=0, description="Voxel edge of the SAA image, m (the "
                               "shipped RDM weights were trained with 0.1).")
    saa_bounds: tuple[float, float, float, float, float, float] | None = Field(
        None, description="SAA grid xmin,xmax,ymin,ymax,zmin,zmax (world, m); None: the "
                          "vertical radar's path grown by saa_max_range_m, z: saa_heights.")
    saa_heights: tuple[float, float] = Field((-0.2, 2.5), description="World height span of "
                                             "the SAA grid when saa_bounds is None, m.")
    saa_max_range_m: float = Field(3.0, gt=0, description="Farthest voxel an aperture position "
                                   "contributes to, m.")
    saa_fov_deg: tuple[float, float] = Field(
        (50.0, 20.0), description="Half-angles (azimuth, elevation) of the SAA's field-of-view "
        "mask in the vertical radar's board frame, degrees; the default is the AWR1843BOOST's "
        "6 dB beam. Mounted vertically, the board's elevation is the horizontal direction.")
    saa_step_m: float | None = Field(None, gt=0, description="Aperture resampling step, m "
                                     "(None: a quarter wavelength).")
    saa_threshold: float = Field(0.35, ge=0, le=1, description="SAA voxels kept above this "
                                 "fraction of the image maximum.")
    saa_local_max: bool = Field(False, description="Keep only SAA voxels that are the maximum "
                                "of their 3x3x3 neighbourhood (off: every voxel above "
                                "saa_threshold, as in the paper).")
    saa_oversample: int = Field(4, ge=2, description="Range-profile zero-padding factor.")
    device: str = Field("cpu", description="Torch device of back-projection and the network.")
    # RDM
    weights: Path | None = Field(None, description="RDM checkpoint (None: shipped weights).")
    rdm_threshold: float = Field(0.5, gt=0, lt=1, description="Clean-probability threshold.")
    rdm_threshold_without_saa: float | None = Field(
        None, gt=0, lt=1, description="Clean-probability threshold when the network sees no SAA "
        "cloud (SAA off, or a sequence without the vertical radar); None: rdm_threshold.")
    fusion: bool = Field(True, description="Kalman-style temporal fusion of probabilities.")
    fusion_voxel_m: float = Field(0.2, gt=0, description="Voxel of the temporal fusion, m.")
    rdm_points_per_frame: int = Field(2048, ge=0, description="With fusion: the network scores "
                                      "at most this many NCA points per frame, a fresh uniform "
                                      "random sample of the accumulated cloud (and, weights "
                                      "that score SAA points, the SAA points at the same "
                                      "fraction), and every point gets its voxel's fused "
                                      "probability (a point in a voxel not scored yet waits); "
                                      "0: every point, every frame.")
    saa_points: Literal["network", "outliers", "confirmed"] = Field(
        "network", description="How SAA points join the output with RDM: 'network', those "
        "whose clean probability reaches rdm_threshold, as in the paper (the final cloud is "
        "P[label=1] over NCA and SAA points; needs weights trained to score SAA points, "
        "FeatureConfig.classify_saa; with other weights it acts as 'outliers'); 'outliers', "
        "every SAA point that survives statistical outlier removal (the rule of the pipeline "
        "without RDM); 'confirmed', only SAA points within saa_confirm_radius_m of a clean NCA "
        "point.")
    saa_confirm_radius_m: float = Field(0.25, ge=0, description="Radius of saa_points "
                                        "'confirmed', m (0: no SAA points).")
    line_of_sight: bool = Field(False, description="With RDM: leave out the clean NCA points "
                                "that lie behind a wall of confident points as seen from where "
                                "they were detected (multipath mirror images; "
                                "dreampcd.pipeline.occlusion).")
    line_of_sight_confidence: float = Field(0.5, gt=0, lt=1, description="Clean probability "
                                            "from which NCA and SAA points make the walls of "
                                            "line_of_sight.")
    fill_threshold: float | None = Field(
        None, gt=0, lt=1, description="With RDM and an SAA cloud, hole filling: an NCA point "
        "whose probability is below the threshold but reaches this one joins the output when no "
        "kept point lies within fill_radius_m of it and it was detected within "
        "fill_max_range_m (the Chamfer distance's coverage term punishes empty regions "
        "quadratically; without an SAA cloud the filled points were mostly ghosts, "
        "docs/evaluation.md); None: off.")
    fill_radius_m: float = Field(1.5, gt=0, description="Hole filling: the emptiness radius, m.")
    fill_max_range_m: float = Field(8.0, gt=0, description="Hole filling: the farthest range "
                                    "from where a point was detected, m.")
    saa_height_clamp: bool = Field(False, description="Clamp the heights of the output's NCA "
                                   "points into the span (lowest to highest) of its SAA points: "
                                   "the horizontal radar resolves elevation poorly and places "
                                   "points below the floor and above the ceiling, the vertical "
                                   "radar's aperture does not; no effect without SAA points.")
    # statistical outlier removal (the pipeline without RDM)
    outlier_neighbours: int = Field(16, ge=1, description="k of statistical outlier removal.")
    outlier_std_ratio: float = Field(1.0, gt=0, description="Std ratio of outlier removal.")
    seed: int = Field(0, description="Seed of every random choice (the NCA cap).")

    @model_validator(mode="after")
    def _check(self) -> PipelineConfig:
        if len(set(self.without)) != len(self.without):
            raise ValueError(f"'without' lists a stage twice: {self.without}")
        if self.saa_bounds is not None:
            b = self.saa_bounds
            if not (b[0] < b[1] and b[2] < b[3] and b[4] < b[5]):
                raise ValueError(f"saa_bounds must be increasing pairs, got {b}")
        if not self.saa_heights[0] < self.saa_heights[1]:
            raise ValueError(f"saa_heights must be (lowest, highest), got {self.saa_heights}")
        return self

    def uses(self, stage: Stage) -> bool:
        return stage not in self.without

    @classmethod
    def with_defaults(cls, data: dict) -> dict:
        """A config as written to JSON (``model_dump_json``), by this or an older version, with
        the current default for every field it lacks, also inside the nested options
        (``point_cloud``): a new option is off by default, so that is what the older run did."""
        def merge(default, given):
            if not (isinstance(default, dict) and isinstance(given, dict)):
                return given
            return {**default, **{k: merge(default.get(k), v) for k, v in given.items()}}

        return merge(json.loads(cls().model_dump_json()), data)

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> PipelineConfig:
        data = read_yaml(path, "pipeline configuration") or {}
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise ConfigError(f"{path}: invalid pipeline configuration: {exc}") from None
