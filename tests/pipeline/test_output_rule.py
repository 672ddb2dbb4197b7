"""The output rule's height clamp: NCA heights into the span of the kept SAA points."""

import numpy as np

from dreampcd.pipeline import PipelineConfig
from dreampcd.pipeline.core import SOURCE_NCA, SOURCE_SAA, output_cloud
from dreampcd.pointcloud import PointCloud


def _clouds():
    nca_xyz = np.array([[1.0, 2.0, -0.9], [1.5, 0.5, 1.0], [3.0, -1.0, 3.4], [2.0, 2.0, 0.1]])
    nca = PointCloud(nca_xyz, {"probability": [0.9, 0.9, 0.9, 0.1]}, "world")
    saa_xyz = np.array([[1.0, 1.0, 0.0], [2.0, 1.0, 1.2], [2.5, 0.0, 2.4], [0.0, 0.0, -5.0]])
    saa = PointCloud(saa_xyz, {"probability": [0.8, 0.8, 0.8, 0.1], "intensity": np.ones(4)},
                     "world")
    return nca, saa


def test_height_clamp_moves_nca_points_into_the_saa_span():
    nca, saa = _clouds()
    plain = output_cloud(nca, saa, 0.5, "network", PipelineConfig())
    clamped = output_cloud(nca, saa, 0.5, "network", PipelineConfig(saa_height_clamp=True))
    assert len(clamped) == len(plain) == 6  # three NCA and three SAA points reach 0.5
    is_nca = clamped["source"] == SOURCE_NCA
    # the unconfident SAA point at z = -5 is not kept and does not widen the span 0 .. 2.4
    np.testing.assert_allclose(clamped.xyz[is_nca, 2], [0.0, 1.0, 2.4])
    np.testing.assert_allclose(clamped.xyz[is_nca, :2], plain.xyz[is_nca, :2])
    np.testing.assert_allclose(plain.xyz[is_nca, 2], [-0.9, 1.0, 3.4])
    saa_rows = clamped["source"] == SOURCE_SAA
    np.testing.assert_array_equal(clamped.xyz[saa_rows], plain.xyz[saa_rows])
    np.testing.assert_array_equal(clamped["probability"], plain["probability"])


def test_height_clamp_needs_saa_points():
    nca, saa = _clouds()
    config = PipelineConfig(saa_height_clamp=True)
    alone = output_cloud(nca, None, 0.5, "network", config)
    np.testing.assert_allclose(alone.xyz[:, 2], [-0.9, 1.0, 3.4])
    none_kept = output_cloud(nca, saa.with_attributes(probability=np.zeros(4)), 0.5, "network",
                             config)
    np.testing.assert_allclose(none_kept.xyz[:, 2], [-0.9, 1.0, 3.4])
