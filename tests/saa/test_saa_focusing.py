"""Point targets focused by back-projection along a straight aperture: position, width,
resolution of two targets, flat phase, FoV, pose errors. Echoes are synthesised analytically."""

from __future__ import annotations

import math

import numpy as np
import pytest
from saa_synth import echoes, straight_aperture

from dreampcd.radar.config import RadarConfig
from dreampcd.saa import BackProjector, FieldOfView, VoxelGrid, range_compress

CONFIG = RadarConfig.preset("radareyes-vertical")
LAMBDA = CONFIG.wavelength_m


def focus(targets, grid, length=0.4, step=None, offsets=None, fov=None, with_rotations=True,
          remove_rvp=True, amplitudes=None, positions=None):
    tx, rx, rot, sensor = straight_aperture(CONFIG, length, step or LAMBDA / 4, offsets)
    adc = echoes(CONFIG, tx, rx, targets, amplitudes)
    profiles, axis = range_compress(adc, CONFIG, remove_rvp=remove_rvp)
    if offsets is not None:  # the processor only knows the nominal (error-free) poses
        tx, rx, rot, sensor = straight_aperture(CONFIG, length, step or LAMBDA / 4)
    sel = slice(None) if positions is None else positions
    bp = BackProjector(grid, axis, fov=fov)
    bp.push(profiles[sel], tx[sel], rx[sel], rot[sel] if with_rotations else None, sensor[sel])
    return bp


def line_grid(y, half_width, voxel, z=0.0):
    return VoxelGrid((-half_width, half_width, y - voxel / 2, y + voxel / 2, z - voxel / 2,
                      z + voxel / 2), voxel)


def minus3db_width(x, mag):
    """-3 dB width of the main lobe around the maximum, by linear interpolation."""
    p = mag**2 / (mag**2).max()
    i = int(np.argmax(p))
    left = i
    while left > 0 and p[left] > 0.5:
        left -= 1
    right = i
    while right < p.size - 1 and p[right] > 0.5:
        right += 1
    assert 0 < left and right < p.size - 1, "main lobe not inside the line"
    xl = np.interp(0.5, [p[left], p[left + 1]], [x[left], x[left + 1]])
    xr = np.interp(0.5, [p[right], p[right - 1]], [x[right], x[right - 1]])
    return xr - xl


@pytest.mark.parametrize("target", [(0.037, 3.013, 0.0), (-0.062, 2.968, 0.0)])
def test_peak_at_the_true_position_within_one_voxel(target):
    # 1 cm voxels sample the 1.9 cm synthetic resolution (L = 0.3 m at 3 m) twice per cell
    voxel = 0.01
    target = np.array(target)
    grid = VoxelGrid((-0.2, 0.2, 2.85, 3.15, -voxel / 2, voxel / 2), voxel)
    mag = np.abs(focus(target, grid, length=0.3).image())[:, :, 0]
    i, j = np.unravel_index(np.argmax(mag), mag.shape)
    peak = np.array([grid.axis_centres(0)[i], grid.axis_centres(1)[j]])
    assert np.all(np.abs(peak - target[:2]) <= voxel), (peak, target)


@pytest.mark.parametrize(("length", "rng"), [(0.4, 2.0), (0.3, 1.2)])
def test_cross_range_width_matches_synthetic_aperture_and_beats_real_beam(length, rng):
    target = np.array([0.0, rng, 0.0])
    grid = line_grid(rng, 0.45, 0.001)
    x = grid.axis_centres(0)
    synthetic = np.abs(focus(target, grid, length=length).image()[:, 0, 0])
    width = minus3db_width(x, synthetic)
    expected = LAMBDA * rng / (2 * length)
    assert abs(width - expected) <= 0.25 * expected, (width, expected)
    # the real aperture alone: one position (the middle one), the 8-element virtual array
    tx, *_ = straight_aperture(CONFIG, length, LAMBDA / 4)
    middle = len(tx) // 2
    real = np.abs(focus(target, grid, length=length, positions=slice(middle, middle + 1))
                  .image()[:, 0, 0])
    real_width = minus3db_width(x, real)
    assert real_width >= 3 * width, (real_width, width)


def test_two_targets_inside_one_real_beam_are_resolved():
    rng, length = 2.0, 0.4
    resolution = LAMBDA * rng / (2 * length)
    sep = 2 * resolution
    targets = np.array([[-sep / 2, rng, 0.0], [sep / 2, rng, 0.0]])
    grid = line_grid(rng, 0.1, 0.0005)
    x = grid.axis_centres(0)

    def peaks_and_dip(mag):
        near = [int(np.argmax(np.where(np.abs(x - t) < resolution / 2, mag, 0))) for t in
                targets[:, 0]]
        dip = mag[near[0]:near[1] + 1].min()
        return x[near], min(mag[near]), dip

    mag = np.abs(focus(targets, grid).image()[:, 0, 0])
    at, peak, dip = peaks_and_dip(mag)
    assert np.all(np.abs(at - targets[:, 0]) < resolution / 4)
    assert dip < peak / math.sqrt(2)  # at least 3 dB between them
    # both lie inside one real-aperture beam: the real aperture shows one lobe, no dip
    tx, *_ = straight_aperture(CONFIG, length, LAMBDA / 4)
    m = len(tx) // 2
    real = np.abs(focus(targets, grid, positions=slice(m, m + 1)).image()[:, 0, 0])
    _, real_peak, real_dip = peaks_and_dip(real)
    assert real_dip > 0.95 * real_peak


@pytest.mark.parametrize("remove_rvp", [True, False])
@pytest.mark.parametrize("rng", [1.5, 9.0])
def test_phase_of_a_point_target_is_flat_across_the_aperture(remove_rvp, rng):
    target = np.array([0.02, rng, 0.01])
    v = 0.002
    grid = VoxelGrid((target[0] - v / 2, target[0] + v / 2, rng - v / 2, rng + v / 2,
                      target[2] - v / 2, target[2] + v / 2), v)
    tx, rx, rot, sensor = straight_aperture(CONFIG, 0.4, LAMBDA / 4)
    adc = echoes(CONFIG, tx, rx, target)
    profiles, axis = range_compress(adc, CONFIG, remove_rvp=remove_rvp)
    phases = []
    for p in range(0, len(tx), 40):
        bp = BackProjector(grid, axis)
        bp.push(profiles[p:p + 1], tx[p:p + 1], rx[p:p + 1])
        phases.append(np.angle(bp.image().ravel()[0]))
    phases = np.array(phases)
    # amplitude-1, zero-phase target: every position, each averaged over its 12 channels,
    # must come back with phase 0 (a wrong carrier or RVP term gives a phase ramp or offset)
    assert np.max(np.abs(phases)) < 0.05, phases


def test_rvp_is_a_real_phase_at_long_range():
    """Guard for the test above: at 9 m the residual video phase is far from negligible."""
    tau = 2 * 9.0 / 299_792_458.0
    assert math.pi * CONFIG.slope_hz_per_s * tau**2 > 0.5


def test_target_behind_the_radar_contributes_nothing():
    behind = np.array([0.0, -1.5, 0.0])
    v = 0.005  # voxel centres on the target (x = 0, y = -1.5)
    grid = VoxelGrid((-4.5 * v, 4.5 * v, -1.5 - 4.5 * v, -1.5 + 4.5 * v, -v / 2, v / 2), v)
    fov = FieldOfView(max_range_m=4.0)
    masked = focus(behind, grid, fov=fov)
    assert np.all(masked.counts() == 0)
    assert np.all(masked.image() == 0)
    # control: without the FoV mask the same echoes focus there
    unmasked = np.abs(focus(behind, grid, fov=fov, with_rotations=False).image())
    assert unmasked.max() > 0.5
    # and a target in front is imaged as usual with the mask
    front_grid = VoxelGrid((-4.5 * v, 4.5 * v, 1.5 - 4.5 * v, 1.5 + 4.5 * v, -v / 2, v / 2), v)
    front = np.abs(focus(-behind, front_grid, fov=fov).image())
    assert front.max() > 0.5


def test_quarter_wavelength_pose_errors_defocus_the_peak():
    rng = np.random.default_rng(7)
    target = np.array([0.0, 2.0, 0.0])
    grid = line_grid(2.0, 0.05, 0.001)
    n = len(straight_aperture(CONFIG, 0.4, LAMBDA / 4)[0])

    def offsets(size):
        d = rng.standard_normal((n, 3))
        return size * d / np.linalg.norm(d, axis=1, keepdims=True)

    clean = np.abs(focus(target, grid).image()).max()
    small = np.abs(focus(target, grid, offsets=offsets(LAMBDA / 50)).image()).max()
    quarter = np.abs(focus(target, grid, offsets=offsets(LAMBDA / 4)).image()).max()
    assert small > 0.9 * clean  # sub-millimetre poses keep the focus
    assert quarter < 0.5 * clean  # a quarter wavelength per position destroys it
