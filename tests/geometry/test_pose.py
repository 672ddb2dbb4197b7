import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dreampcd.errors import FormatError, GeometryError
from dreampcd.geometry import (
    Pose,
    Trajectory,
    read_radareyes_poses,
    read_tum,
    write_radareyes_poses,
    write_tum,
)


def test_slerp_halfway_between_two_rotations():
    rots = Rotation.from_euler("z", [[0], [90]], degrees=True)
    traj = Trajectory([0.0, 2.0], [[0, 0, 0], [2, 0, 0]], rots)
    mid = traj.at(1.0)
    assert mid.rotation.magnitude() == pytest.approx(np.radians(45))
    np.testing.assert_allclose(mid.rotation.as_euler("xyz", degrees=True), [0, 0, 45], atol=1e-9)
    np.testing.assert_allclose(mid.translation, [1, 0, 0])


def test_extrinsic_composition_order():
    # body yawed 90 degrees at x = 1; sensor mounted 1 m forward (+x of the body)
    body = Trajectory([0.0, 1.0], [[1, 0, 0]] * 2,
                      Rotation.from_euler("z", [[90], [90]], degrees=True))
    sensor = body.compose(Pose(Rotation.identity(), np.array([1.0, 0, 0])))
    np.testing.assert_allclose(sensor.at(0.5).translation, [1, 1, 0], atol=1e-12)
    # the swapped order would put it at (2, 0, 0)
    swapped = Pose(Rotation.identity(), np.array([1.0, 0, 0])) @ body.at(0.5)
    assert not np.allclose(swapped.translation, [1, 1, 0])


def test_inverse_and_apply():
    rng = np.random.default_rng(1)
    pose = Pose(Rotation.random(random_state=2), rng.normal(size=3))
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose(pose.inverse().apply(pose.apply(pts)), pts, atol=1e-12)
    np.testing.assert_allclose((pose @ pose.inverse()).as_matrix(), np.eye(4), atol=1e-12)


def test_bad_trajectories_are_clear_errors():
    rots = Rotation.identity(2)
    with pytest.raises(GeometryError, match="increase"):
        Trajectory([1.0, 1.0], np.zeros((2, 3)), rots)
    with pytest.raises(GeometryError, match="not finite"):
        Trajectory([0.0, 1.0], [[0, 0, np.nan], [0, 0, 0]], rots)
    with pytest.raises(GeometryError, match="norm"):
        Trajectory.from_xyz_quat([0.0], [[0, 0, 0]], [[0, 0, 0, 2.0]])
    traj = Trajectory([0.0, 1.0], np.zeros((2, 3)), rots)
    with pytest.raises(GeometryError, match="outside"):
        traj.at(1.5)
    np.testing.assert_allclose(traj.at(1.5, clamp=True).translation, 0)


def test_trajectory_files_roundtrip(tmp_path):
    t = np.linspace(0, 1, 11)
    rots = Rotation.from_euler("z", np.linspace(0, 1, 11)[:, None])
    traj = Trajectory(t, np.column_stack([t, t**2, 0 * t]), rots)
    write_radareyes_poses(tmp_path / "pose.txt", traj)
    back = read_radareyes_poses(tmp_path / "pose.txt")
    np.testing.assert_allclose(back.positions, traj.positions, atol=1e-8)
    np.testing.assert_allclose(back.times, t, atol=1e-6)
    write_tum(tmp_path / "traj.tum", traj)
    tum = read_tum(tmp_path / "traj.tum")
    np.testing.assert_allclose(tum.rotations.as_quat(), rots.as_quat(), atol=1e-8)
    (tmp_path / "timestamp.txt").write_text("# h\n0.0\n# t\n")
    with pytest.raises(FormatError, match="11 poses but"):
        read_radareyes_poses(tmp_path / "pose.txt")


def test_equality_compares_the_transforms():
    a = Pose.from_xyz_quat([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    assert a == Pose.from_xyz_quat([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, -1.0])  # -q: same rotation
    assert a != Pose.from_xyz_quat([1.0, 2.0, 3.5], [0.0, 0.0, 0.0, 1.0])
    assert a != Pose.from_xyz_quat([1.0, 2.0, 3.0], [0.0, 0.0, 1.0, 0.0])
    assert Pose.identity() == Pose.identity() and a != "pose"


def test_trajectory_equality_compares_the_samples():
    rot = Rotation.from_euler("z", [[0.0], [0.5], [1.0]])
    t = Trajectory(np.arange(3.0), np.zeros((3, 3)), rot)
    assert t == Trajectory(np.arange(3.0), np.zeros((3, 3)), rot[[0, 1, 2]])
    assert t != Trajectory(np.arange(3.0), np.ones((3, 3)), rot)  # was: ValueError (ambiguous)
    assert t != Trajectory(np.arange(3.0) + 1, np.zeros((3, 3)), rot)
    assert t != Trajectory(np.arange(3.0), np.zeros((3, 3)), rot, name="other")
    mount = Pose.from_xyz_quat([0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    assert t.compose(mount) == t.compose(mount) and t.compose(mount) != t
