"""NCA throughput: accumulate 300 frames of ~300 points with a 20,000-point cap.

Prints the median total time (over repeats) of `NonCoherentAccumulator.update` (push a frame and
read the accumulated cloud, as `dreampcd accumulate` does), and of a plain reference with the
same semantics: ``PointCloud.concatenate`` of the previous accumulated cloud and the new world
frame, then a seeded random subsample past the cap, every frame. Also times the uncapped case
against the naive "concatenate every frame so far" reference. Floor (issue 4): under 1 s.

    .venv/bin/python benchmarks/accumulate.py [--frames 300] [--points 300] [--repeats 5]

With ``--sequence-frames N`` it also writes a synthetic RadarEyes sequence of N full-size
``radareyes-horizontal`` frames (128 loops x 3 TX x 4 RX x 128 samples, 20 point targets) to a
temporary folder and times `accumulate_sequence` (read ADC, single-frame cloud, pose, NCA, write)
against the single-frame point clouds alone on the same cubes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import median_time
from scipy.spatial.transform import Rotation

from dreampcd.geometry import Pose
from dreampcd.nca import NonCoherentAccumulator
from dreampcd.pointcloud import PointCloud

ATTRIBUTES = ("doppler", "range", "snr", "snr_angle", "azimuth", "elevation")


def make_frames(n_frames: int, n_points: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    frames = []
    for f in range(n_frames):
        n = int(rng.integers(n_points * 0.8, n_points * 1.2 + 1))
        xyz = rng.normal(size=(n, 3)).astype(np.float32) * [5, 10, 1]
        attrs = {a: rng.random(n).astype(np.float32) for a in ATTRIBUTES}
        pose = Pose(Rotation.from_euler("z", 0.01 * f), np.array([0.05 * f, 0.0, 0.0]))
        frames.append((PointCloud(xyz, attrs), pose, 0.1 * f))
    return frames


def run_accumulator(frames, cap):
    acc = NonCoherentAccumulator(max_points=cap, seed=0)
    out = None
    for cloud, pose, t in frames:
        out = acc.update(cloud, pose, t)
    return out


def run_reference_capped(frames, cap):
    rng = np.random.default_rng(0)
    acc = PointCloud.empty(frame="world")
    for f, (cloud, pose, t) in enumerate(frames, start=1):
        world = cloud.transform(pose, "world").with_attributes(time=t, frame=f)
        acc = PointCloud.concatenate([acc, world]) if len(acc) else world
        if cap is not None and len(acc) > cap:
            acc = acc.select(np.sort(rng.choice(len(acc), cap, replace=False)))
    return acc


def run_reference_all(frames):
    worlds = []
    out = None
    for f, (cloud, pose, t) in enumerate(frames, start=1):
        worlds.append(cloud.transform(pose, "world").with_attributes(time=t, frame=f))
        out = PointCloud.concatenate(worlds)
    return out


def synthetic_sequence(path: Path, n_frames: int, seed: int = 0) -> None:
    """A sequence of full-size horizontal-radar frames: 20 static point targets, moving radar."""
    from dreampcd.datasets import SequenceWriter
    from dreampcd.geometry import Trajectory
    from dreampcd.geometry.rig import EXTRINSICS
    from dreampcd.radar import SPEED_OF_LIGHT, RadarConfig

    cfg = RadarConfig.preset("radareyes-horizontal")
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 0.1 * n_frames + 0.2, 0.01)
    body = Trajectory(t, np.column_stack([0.5 * t, 0 * t, 0 * t]),
                      Rotation.from_euler("z", 0.2 * t[:, None]))
    radar = body.compose(EXTRINSICS["1843_azi"])
    targets = np.column_stack([rng.uniform(-4, 4, 20), rng.uniform(2, 12, 20),
                               rng.uniform(-0.5, 0.7, 20)])
    w = SequenceWriter(path)
    w.write_body_trajectory(body)
    times = 0.05 + 0.1 * np.arange(n_frames)
    w.write_radar_timestamps("1843_azi", times)
    tx, rx = cfg.antenna_positions_m("tx"), cfg.antenna_positions_m("rx")
    t_n = np.arange(cfg.adc_samples) / cfg.sample_rate_hz
    s_, f_s = cfg.slope_hz_per_s, cfg.adc_start_frequency_hz
    for n, t0 in enumerate(times, start=1):
        pose = radar.at(float(t0))
        local = pose.inverse().apply(targets)  # (K, 3) radar frame, radar still within a frame
        tau = (np.linalg.norm(local[:, None] - tx[None], axis=-1)[:, :, None]
               + np.linalg.norm(local[:, None] - rx[None], axis=-1)[:, None, :]) / SPEED_OF_LIGHT
        tau = tau[:, None, :, :, None]  # (K, loop, tx, rx, sample)
        cube = np.exp(2j * np.pi * (f_s * tau + s_ * tau * t_n - s_ * tau**2 / 2)).sum(axis=0)
        cube = np.broadcast_to(cube, (cfg.chirp_loops, *cube.shape[1:]))
        noise = rng.normal(size=(2, *cube.shape)) * 0.05
        w.write_radar_frame("1843_azi", n, (cube + noise[0] + 1j * noise[1]).astype(np.complex64))


def time_sequence(n_frames: int) -> None:
    from dreampcd.datasets import Sequence
    from dreampcd.dsp import single_frame_point_cloud
    from dreampcd.nca.sequence import accumulate_sequence

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "seq"
        synthetic_sequence(path, n_frames)
        seq = Sequence(path)
        cfg = seq.radar_config("1843_azi")
        cubes = [seq.read_cube("1843_azi", n) for n in seq.frame_numbers("1843_azi")]
        start = time.perf_counter()
        for cube in cubes:
            single_frame_point_cloud(cube, cfg)
        t_dsp = time.perf_counter() - start
        summary = accumulate_sequence(path, Path(tmp) / "out", progress=False)
        per = summary.seconds / n_frames
        print(f"sequence {n_frames} full-size frames: accumulate_sequence {per * 1e3:.0f} ms/frame "
              f"({summary.points_last} points at the end); single-frame clouds alone "
              f"{t_dsp / n_frames * 1e3:.0f} ms/frame (cubes already in memory) -> whole command "
              f"{summary.seconds / t_dsp:.2f}x the DSP alone")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--points", type=int, default=300)
    parser.add_argument("--cap", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sequence-frames", type=int, default=0,
                        help="also time accumulate_sequence on a synthetic sequence")
    args = parser.parse_args()
    frames = make_frames(args.frames, args.points)
    total = sum(len(c) for c, _, _ in frames)
    print(f"{args.frames} frames, {total} points in all ({total / args.frames:.0f} per frame), "
          f"cap {args.cap}, median of {args.repeats} runs")

    t_acc, out = median_time(lambda: run_accumulator(frames, args.cap), args.repeats)
    t_ref, ref = median_time(lambda: run_reference_capped(frames, args.cap), args.repeats)
    assert len(out) == len(ref) == min(total, args.cap)
    print(f"capped   NonCoherentAccumulator.update: {t_acc:.3f} s total, "
          f"{1e3 * t_acc / args.frames:.2f} ms/frame  (floor: < 1 s)")
    print(f"capped   reference concatenate+subsample: {t_ref:.3f} s total  "
          f"-> ratio reference/accumulator {t_ref / t_acc:.1f}x")

    t_all, out = median_time(lambda: run_accumulator(frames, None), args.repeats)
    t_naive, ref = median_time(lambda: run_reference_all(frames), args.repeats)
    assert len(out) == len(ref) == total
    np.testing.assert_allclose(out.xyz, ref.xyz, atol=1e-5)
    print(f"uncapped NonCoherentAccumulator.update: {t_all:.3f} s total")
    print(f"uncapped reference concatenate-everything: {t_naive:.3f} s total  "
          f"-> ratio {t_naive / t_all:.1f}x")
    if args.sequence_frames:
        time_sequence(args.sequence_frames)


if __name__ == "__main__":
    main()
