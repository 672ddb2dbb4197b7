"""The ego-motion Doppler residual: static targets give 0, a moving one its own radial speed."""

import numpy as np
from scipy.spatial.transform import Rotation

from dreampcd.geometry.pose import Trajectory
from dreampcd.nca.doppler import radar_velocity, static_doppler_residual, with_doppler_residual
from dreampcd.pointcloud import PointCloud


def _turning_trajectory():
    """A radar driving a circle of radius 2 m at 0.5 m/s, boresight (y) along the motion."""
    times = np.arange(0.0, 4.0, 0.01)
    angle = 0.25 * times
    xyz = np.column_stack([2 * np.sin(angle), 2 - 2 * np.cos(angle), np.full_like(times, 0.4)])
    # radar y axis along the direction of motion (cos a, sin a): yaw = a - 90 degrees
    rotation = Rotation.from_euler("z", (angle - np.pi / 2)[:, None])
    return Trajectory(times, xyz, rotation, "circle")


def _radar_frame(trajectory, t, world_points):
    pose = trajectory.at(t)
    return pose.rotation.inv().apply(world_points - pose.translation)


def test_static_targets_have_zero_residual_and_a_mover_its_radial_speed():
    trajectory = _turning_trajectory()
    rng = np.random.default_rng(3)
    world = rng.uniform([-4, -4, 0], [6, 6, 2], (50, 3))
    t, h = 2.0, 1e-4
    radar = _radar_frame(trajectory, t, world)
    # independent computation: the range rate as a finite difference of the ranges
    ranges = [np.linalg.norm(_radar_frame(trajectory, t + s, world), axis=1) for s in (-h, h)]
    range_rate = (ranges[1] - ranges[0]) / (2 * h)
    assert np.ptp(range_rate) > 0.5  # the test sees real geometry, not a constant
    cloud = PointCloud(radar.astype(np.float32), {"doppler": range_rate.astype(np.float32)})
    residual = with_doppler_residual(cloud, trajectory, t)["doppler_residual"]
    # the backward difference over 20 ms on a 0.25 rad/s turn: well below a Doppler bin
    np.testing.assert_allclose(residual, 0.0, atol=0.01)
    moving = cloud.with_attributes(doppler=range_rate + 0.7)
    np.testing.assert_allclose(static_doppler_residual(moving, radar_velocity(trajectory, t)),
                               0.7, atol=0.01)


def test_velocity_is_in_the_radar_frame_and_zero_before_the_start():
    trajectory = _turning_trajectory()
    # a 20 ms chord of the turn: 0.5 m/s forward, v w dt / 2 = 1.25 mm/s sideways
    np.testing.assert_allclose(radar_velocity(trajectory, 1.0), [0.00125, 0.5, 0.0], atol=1e-4)
    np.testing.assert_allclose(radar_velocity(trajectory, -1.0), 0.0, atol=1e-12)


def test_a_point_at_the_origin_is_finite():
    origin = PointCloud(np.zeros((1, 3), np.float32), {"doppler": np.array([0.2], np.float32)})
    np.testing.assert_allclose(static_doppler_residual(origin, [0, 1, 0]), [0.2])
