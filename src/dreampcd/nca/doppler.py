"""Ego-motion Doppler check of single-frame detections.

A static target in unit direction ``u`` (radar frame) seen by a radar that moves with velocity
``v`` (radar frame, m/s) closes at the range rate ``-v . u``. A detection's measured radial
velocity (``doppler``, m/s, the range rate: negative when approaching) minus that prediction is
its ``doppler_residual``: about 0 for the static world, and for a moving target its own radial
speed. CFAR false alarms and many multipath paths do not obey the static-world geometry, so the
residual is evidence for the RDM network (`dreampcd.rdm.features.FeatureConfig.doppler_residual`).

The radar's velocity comes from its trajectory by a backward difference over ``dt_s`` (causal:
poses up to the frame time only); before the trajectory's start it is 0.
"""

from __future__ import annotations

import numpy as np

from dreampcd.pointcloud import PointCloud

VELOCITY_DT_S = 0.02


def radar_velocity(trajectory, time_s: float, dt_s: float = VELOCITY_DT_S) -> np.ndarray:
    """float64 (3,): the radar's velocity at ``time_s`` in its own frame (m/s), from the poses
    at ``time_s - dt_s`` and ``time_s`` (clamped to the trajectory's span)."""
    poses = trajectory.at(np.array([time_s - dt_s, time_s], np.float64), clamp=True)
    positions = np.asarray(poses.translation, np.float64).reshape(2, 3)
    return poses.rotation[1].inv().apply((positions[1] - positions[0]) / dt_s)


def static_doppler_residual(cloud: PointCloud, velocity: np.ndarray) -> np.ndarray:
    """float32 (N,): ``doppler - (-velocity . u)`` for every point of a radar-frame ``cloud``
    (``u`` the unit vector to the point; a point at the origin has residual ``doppler``)."""
    xyz = cloud.xyz.astype(np.float64)
    norm = np.linalg.norm(xyz, axis=1, keepdims=True)
    unit = np.divide(xyz, norm, out=np.zeros_like(xyz), where=norm > 0)
    expected = -unit @ np.asarray(velocity, np.float64).reshape(3)
    return (cloud["doppler"].astype(np.float64) - expected).astype(np.float32)


def with_doppler_residual(cloud: PointCloud, trajectory, time_s: float) -> PointCloud:
    """The radar-frame single-frame ``cloud`` with its ``doppler_residual`` attribute (see the
    module docstring); ``trajectory`` is the radar's, ``time_s`` the frame time."""
    return cloud.with_attributes(
        doppler_residual=static_doppler_residual(cloud, radar_velocity(trajectory, time_s)))
