"""Metric throughput: Chamfer / F-score (KD-tree) against brute force, EMD exact vs Sinkhorn.

Clouds are synthetic: a LiDAR-like reference on the walls and floor of a 8 m x 6 m room and a
radar-like output (points near the walls with 5 cm noise plus 20 % uniform clutter). Prints the
median time (over repeats) of each metric and the ratio against a plain reference in the same run:

- `chamfer_terms` (cKDTree) vs chunked NumPy pairwise distances on the same clouds;
- `earth_movers_distance` exact (POT network simplex) for N = 512, 1024, 2048 points and the
  Sinkhorn option at N <= ``--sinkhorn-max`` (time ratio and relative value difference);
- `evaluate` (CD + EMD 2048 + F-score at 0.1/0.2/0.3 m) at the table's sizes.

    .venv/bin/python benchmarks/metrics.py [--output 20000] [--reference 30000] [--repeats 3]

With ``--baselines TRAIN TEST`` (two RadarEyes sequence folders, e.g. from the simulator) it also
trains the network baselines on TRAIN (timing each) and prints each baseline's mean per-frame
metrics on TEST against the LiDAR scan nearest in time, cropped to the radar's field of view
(|azimuth| <= 60 deg, |elevation| <= 15 deg, range <= max range), both in the world frame;
RadarHD-style in bird's-eye view only (IoU, 2D Chamfer on a 0.1 m grid).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_time

from dreampcd.metrics import BEVGrid, chamfer_terms, compare_bev, earth_movers_distance, evaluate


def room_clouds(n_out: int, n_ref: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)

    def surface(n: int) -> np.ndarray:
        t = rng.uniform(0, 28, n)  # perimeter of the 8 x 6 room
        x = np.where(t < 8, t, np.where(t < 14, 8, np.where(t < 22, 22 - t, 0)))
        y = np.where(t < 8, 0, np.where(t < 14, t - 8, np.where(t < 22, 6, 28 - t)))
        return np.column_stack([x, y, rng.uniform(0, 2.5, n)])

    ref = surface(n_ref)
    n_clutter = n_out // 5
    out = np.concatenate([surface(n_out - n_clutter) + rng.normal(0, 0.05, (n_out - n_clutter, 3)),
                          rng.uniform([0, 0, 0], [8, 6, 2.5], (n_clutter, 3))])
    return out.astype(np.float32), ref.astype(np.float32)


def brute_force_chamfer(out: np.ndarray, ref: np.ndarray, chunk: int = 2048) -> float:
    """Mean squared NN distance both ways from chunked pairwise distances (the reference)."""
    a, b = out.astype(np.float64), ref.astype(np.float64)
    min_ab = np.full(len(a), np.inf)
    min_ba = np.full(len(b), np.inf)
    b2 = (b ** 2).sum(1)
    for i in range(0, len(a), chunk):
        block = a[i:i + chunk]
        d2 = np.maximum((block ** 2).sum(1)[:, None] + b2[None, :] - 2 * block @ b.T, 0)
        min_ab[i:i + chunk] = d2.min(axis=1)
        min_ba = np.minimum(min_ba, d2.min(axis=0))
    return float(min_ab.mean() + min_ba.mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=int, default=20000, help="output cloud points")
    parser.add_argument("--reference", type=int, default=30000, help="reference cloud points")
    parser.add_argument("--repeats", type=int, default=3, help="repeats per measurement")
    parser.add_argument("--baselines", nargs=2, metavar=("TRAIN", "TEST"),
                        help="also train and evaluate the baselines on two sequences")
    parser.add_argument("--epochs", type=int, default=30, help="baseline training epochs")
    parser.add_argument("--skip-metrics", action="store_true",
                        help="only the baselines part (with --baselines)")
    parser.add_argument("--sinkhorn-max", type=int, default=1024,
                        help="largest N at which Sinkhorn is also timed")
    args = parser.parse_args()
    if not args.skip_metrics:
        run_metrics(args)
    if args.baselines:
        run_baselines(*args.baselines, args.epochs)


def run_metrics(args) -> None:
    out, ref = room_clouds(args.output, args.reference)
    print(f"clouds: output {len(out)} points, reference {len(ref)} points")

    t_kd, cd = median_time(lambda: chamfer_terms(out, ref).value, args.repeats)
    t_bf, cd_bf = median_time(lambda: brute_force_chamfer(out, ref), 1)  # slow: once
    print(f"Chamfer  cKDTree {t_kd * 1e3:8.1f} ms   brute force {t_bf * 1e3:8.1f} ms   "
          f"speed-up x{t_bf / t_kd:.1f}   |CD - CD_bf| / CD = {abs(cd - cd_bf) / cd_bf:.1e}")

    for n in (512, 1024, 2048):
        t_ex, ex = median_time(lambda n=n: earth_movers_distance(out, ref, n).value, args.repeats)
        line = f"EMD N={n:5d}  exact {t_ex * 1e3:8.1f} ms ({ex:.4f} m^2)"
        if n <= args.sinkhorn_max:
            t_sk, sk = median_time(  # slow on CPU: once
                lambda n=n: earth_movers_distance(out, ref, n, method="sinkhorn"), 1)
            line += (f"   sinkhorn(reg 0.05 m^2) {t_sk * 1e3:8.1f} ms ({sk.value:.4f} m^2, "
                     f"converged {sk.converged})   time ratio sinkhorn/exact {t_sk / t_ex:.1f}"
                     f"   value {(sk.value - ex) / ex * 100:+.1f} %")
        print(line, flush=True)

    t_ev, ev = median_time(lambda: evaluate(out, ref), args.repeats)
    print(f"evaluate (CD + EMD 2048 + F@0.1/0.2/0.3) {t_ev * 1e3:.1f} ms: CD {ev.chamfer:.4f} "
          f"m^2, EMD {ev.emd:.4f} m^2, F@0.2 {ev.fscore[0.2]:.3f}")


def lidar_in_fov(sequence, sensor: str, time_s: float) -> np.ndarray:
    """World-frame LiDAR points of the scan nearest in time inside the radar's field of view."""
    from dreampcd.baselines._sequence import nearest_lidar_world, sensor_pose

    world = nearest_lidar_world(sequence, time_s).xyz.astype(np.float64)
    local = sensor_pose(sequence, sensor, time_s).inverse().apply(world)
    r = np.linalg.norm(local, axis=1)
    az = np.arctan2(local[:, 0], local[:, 1])
    el = np.arcsin(np.clip(local[:, 2] / np.maximum(r, 1e-9), -1, 1))
    keep = ((np.abs(az) <= np.radians(60)) & (np.abs(el) <= np.radians(15))
            & (r <= sequence.radar_config(sensor).max_range_m) & (r > 0.3))
    return world[keep]


def run_baselines(train_path: str, test_path: str, epochs: int) -> None:
    import torch

    from dreampcd.baselines import millipcd, radarhd, rpdnet, traditional
    from dreampcd.baselines.radarhd_maps import PolarGrid, range_azimuth_heatmap
    from dreampcd.datasets import Sequence

    torch.set_num_threads(1)
    sensor = "1843_azi"
    train_seq, test_seq = Sequence(train_path), Sequence(test_path)
    config = test_seq.radar_config(sensor)
    trajectory = test_seq.sensor_trajectory(sensor)
    frames = list(test_seq.iter_cubes(sensor))
    refs = [lidar_in_fov(test_seq, sensor, t) for _, t, _ in frames]
    rows = {}

    def table(name, clouds):
        evs = [evaluate(c, r, emd_points=1024) for c, r in zip(clouds, refs, strict=True)]
        ok = [e for e in evs if e.ok]
        rows[name] = (np.mean([e.chamfer for e in ok]) if ok else float("nan"),
                      np.mean([e.emd for e in ok]) if ok else float("nan"),
                      np.mean([e.fscore[0.2] for e in ok]) if ok else float("nan"),
                      np.mean([e.n_output for e in evs]), len(ok))

    for aoa in ("fft", "music"):
        t0 = time.perf_counter()
        out = [f.cloud for f in traditional.TraditionalBaseline(aoa=aoa).run(test_seq)]
        print(f"traditional aoa={aoa}: {(time.perf_counter() - t0) / len(out) * 1e3:.0f} ms/frame")
        table("Traditional" if aoa == "fft" else "MUSIC", out)

    t0 = time.perf_counter()
    samples = rpdnet.samples_from_sequence(train_seq, sensor)
    t1 = time.perf_counter()
    model = rpdnet.fit(samples, epochs=epochs, seed=0, progress=False)
    t2 = time.perf_counter()
    print(f"RPDNet-style: {len(samples)} samples in {t1 - t0:.1f} s, {epochs} epochs in "
          f"{t2 - t1:.1f} s, loss {model.history[0]:.3f} -> {model.history[-1]:.3f}")
    table("RPDNet-style", [rpdnet.predict_cloud(model, c, config, trajectory.at(t))
                           for _, t, c in frames])

    t0 = time.perf_counter()
    msamples = millipcd.samples_from_sequence(train_seq, sensor, window_frames=10, every=2)
    t1 = time.perf_counter()
    mmodel = millipcd.fit(msamples, epochs=epochs * 4, seed=0, progress=False)
    t2 = time.perf_counter()
    print(f"MilliPCD-style: {len(msamples)} samples in {t1 - t0:.1f} s, {epochs * 4} epochs in "
          f"{t2 - t1:.1f} s, loss {mmodel.history[0]:.3f} -> {mmodel.history[-1]:.3f}")
    window, mout = [], []
    for f in traditional.TraditionalBaseline().run(test_seq):
        window = (window + [f])[-10:]
        acc = traditional.accumulate(window)
        origin = trajectory.at(f.time_s).translation
        mout.append(mmodel.predict(acc, origin) if len(acc) else acc)
    table("MilliPCD-style", mout)

    grid = PolarGrid.for_config(config)
    t0 = time.perf_counter()
    hsamples = radarhd.samples_from_sequence(train_seq, sensor, history=4, grid=grid)
    t1 = time.perf_counter()
    hmodel = radarhd.fit(hsamples, epochs=epochs, seed=0, grid=grid, progress=False)
    t2 = time.perf_counter()
    print(f"RadarHD-style: {len(hsamples)} samples in {t1 - t0:.1f} s, {epochs} epochs in "
          f"{t2 - t1:.1f} s, loss {hmodel.history[0]:.3f} -> {hmodel.history[-1]:.3f}")
    heat = [range_azimuth_heatmap(c, config, grid) for _, _, c in frames]
    bev_rows = []
    for i in range(3, len(frames)):
        pred = radarhd.predict_points(hmodel, np.stack(heat[i - 3:i + 1]),
                                      trajectory.at(frames[i][1]))
        bev = BEVGrid.covering(refs[i], cell_m=0.1, margin_m=1.0)
        bev_rows.append(compare_bev(pred, refs[i], bev))
    trad = [f.cloud for f in traditional.TraditionalBaseline().run(test_seq)][3:]
    trad_bev = [compare_bev(c, r, BEVGrid.covering(r, cell_m=0.1, margin_m=1.0))
                for c, r in zip(trad, refs[3:], strict=True)]

    print("\nper-frame means on the test sequence (vs LiDAR in the radar FoV, world frame)")
    print(f"{'method':16s} {'CD m^2':>8s} {'EMD m^2':>8s} {'F@0.2':>6s} {'points':>7s} frames")
    for name, (cd, emd, f, n, k) in rows.items():
        print(f"{name:16s} {cd:8.3f} {emd:8.3f} {f:6.3f} {n:7.0f} {k}")
    for name, bev in (("RadarHD-style", bev_rows), ("Traditional", trad_bev)):
        print(f"BEV {name:13s} IoU {np.mean([b.iou for b in bev]):.3f}  2D CD "
              f"{np.nanmean([b.chamfer_m2 for b in bev]):.3f} m^2")


if __name__ == "__main__":
    main()
