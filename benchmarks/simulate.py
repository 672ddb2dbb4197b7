"""Simulator speed: ms per frame of each sensor and the total for a 10 s ``room`` sequence.

    .venv/bin/python benchmarks/simulate.py [--seconds 10] [--workers 2] [--repeats 3]

Prints (1) the fast echo synthesis against the plain per-sample, per-scatterer sum on the same
small input (median times and their ratio), (2) the median ms per frame of each sensor
(horizontal radar, vertical radar, LiDAR) simulated single-threaded in this process on the
``room`` scene, and (3) the wall time of the whole sequence (both radars + LiDAR) written by
`simulate_sequence` with ``--workers`` processes; the floor is 3 minutes for 10 s.
Times on a shared machine are noisy: compare ratios, read the load average printed, and the
CPU seconds (what the work costs, whatever the load).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _timing import median_time

from dreampcd.geometry import Pose
from dreampcd.geometry.rig import EXTRINSICS
from dreampcd.sim import LidarSimulator, RadarSimulator, make_scene, simulate_sequence
from dreampcd.sim.echo import synthesize, synthesize_reference
from dreampcd.sim.sequence import SimulationOptions, _Context


def _cpu_seconds() -> float:
    """CPU seconds used so far by this process and its finished children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench_synthesis(sim: RadarSimulator, repeats: int) -> None:
    cfg = sim.config
    q_tx, q_rx, amp = sim._paths(1.0)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(amp), min(300, len(amp)), replace=False)
    loops = 8
    times = sim.chirp_times(np.array([1.0]))[0, :loops].reshape(-1)
    rot, pos = sim.poses(times)
    tx_idx = np.tile(np.arange(cfg.n_tx), loops)
    tx = rot.apply(sim._tx_local[tx_idx]) + pos
    rx = np.einsum("cij,rj->cri", rot.as_matrix(), sim._rx_local) + pos[:, None, :]
    args = (q_tx[pick], q_rx[pick], amp[pick], tx, rx, cfg)
    fast = median_time(lambda: synthesize(*args, chirps_per_block=loops * cfg.n_tx), repeats)[0]
    plain = median_time(lambda: synthesize_reference(*args), repeats)[0]
    err = synthesize(*args, chirps_per_block=loops * cfg.n_tx) - synthesize_reference(*args)
    ref = synthesize_reference(*args)
    err_db = 10 * np.log10(np.sum(np.abs(err) ** 2) / np.sum(np.abs(ref) ** 2))
    print(f"  {cfg.name}: {len(pick)} scatterers x {loops} loops: fast {fast * 1e3:.1f} ms, "
          f"plain sum {plain * 1e3:.1f} ms, ratio {plain / fast:.1f}x, error {err_db:.1f} dB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-full", action="store_true", help="only the per-frame figures")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    scene = make_scene("room", 3)
    context = _Context(scene, 3, 3.0, SimulationOptions())
    print("echo synthesis, fast vs plain per-sample sum (same input):")
    for name in ("horizontal", "vertical"):
        bench_synthesis(context.radar(name)[2], args.repeats)
    print("per frame, room scene, one thread (wall ms / CPU ms of this process):")
    for name in ("horizontal", "vertical"):
        starts, _, sim = context.radar(name)
        per = sim.frames_per_epoch()
        # epochs spread over the 3 s: the number of paths changes with the view
        picks = np.linspace(0, len(starts) - per, args.repeats + 1).astype(int) // per * per
        wall, cpu, paths = [], [], []
        for i in picks:
            b = starts[i:i + per]
            t, c = time.perf_counter(), time.process_time()
            sim.simulate_frames(b, np.arange(len(b)))
            wall.append(1e3 * (time.perf_counter() - t) / len(b))
            cpu.append(1e3 * (time.process_time() - c) / len(b))
            paths.append(sim.last_path_count)
        print(f"  {name} radar: {np.median(wall):.1f} / {np.median(cpu):.1f} ms per frame "
              f"(median {np.median(paths):.0f} paths), {len(starts) / 3.0 * args.seconds:.0f} "
              f"frames per {args.seconds:g} s")
    lidar = LidarSimulator(scene)
    pose = Pose(context.truth.rotations[50], context.truth.positions[50]) @ EXTRINSICS["Lidar"]
    wall = 1e3 * median_time(lambda: lidar.scan(pose, 1), args.repeats)[0]
    cpu = 1e3 * median_time(lambda: lidar.scan(pose, 1), args.repeats, cpu=True)[0]
    print(f"  LiDAR: {wall:.1f} / {cpu:.1f} ms per scan ({len(lidar.pattern.directions())} "
          f"beams)")
    if args.skip_full:
        return
    out = Path(tempfile.mkdtemp(prefix="dreampcd-sim-bench-"))
    try:
        t, c = time.perf_counter(), _cpu_seconds()
        simulate_sequence(out / "room", "room", seed=3, seconds=args.seconds, progress=False,
                          workers=args.workers)
        total, cpu = time.perf_counter() - t, _cpu_seconds() - c
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
        print(f"full {args.seconds:g} s room sequence (both radars + LiDAR, {args.workers} "
              f"workers): {total:.1f} s wall, {cpu:.1f} s CPU in all processes "
              f"({cpu / max(1, args.workers):.1f} s per worker), {size:.0f} MB written; "
              f"floor 180 s wall for 10 s; load average now {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
