"""Export and viewer write times for one large cloud (default 200,000 points, 8 attributes).

For every format (PLY, PCD, LAS, LAZ, MCAP) and for the HTML viewer, prints the median write
time over repeats, the throughput, the file size, and the ratio against a plain reference in
the same run: ``numpy.ndarray.tofile`` of the same float32 (N, 11) table (the least any
writer must do). Read-back times are printed for the formats dreampcd reads.

    .venv/bin/python benchmarks/exports.py [--points 200000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from _timing import median_time

from dreampcd.exports import export_point_cloud, load_any_point_cloud
from dreampcd.pointcloud import PointCloud


def make_cloud(n: int, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    names = ("doppler", "range", "snr", "snr_angle", "azimuth", "elevation", "label",
             "probability")
    xyz = rng.normal(size=(n, 3)) * [10, 20, 2]
    return PointCloud(xyz, {k: rng.random(n) for k in names}, frame="world")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-html", action="store_true", help="skip the viewer page")
    args = parser.parse_args()
    cloud = make_cloud(args.points)
    table = cloud.columns(["x", "y", "z", *cloud.attributes])
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref, _ = median_time(lambda: table.tofile(tmp / "ref.bin"), args.repeats)
        print(f"{args.points:,} points x {table.shape[1]} float32 columns "
              f"({table.nbytes / 1e6:.1f} MB); reference tofile {ref * 1e3:.1f} ms")
        print(f"{'format':<8}{'write ms':>10}{'Mpts/s':>9}{'MB':>8}{'x tofile':>10}"
              f"{'read ms':>10}")
        for fmt in ("ply", "pcd", "las", "laz", "mcap"):
            path = tmp / f"c.{fmt}"
            t, _ = median_time(lambda p=path, f=fmt: export_point_cloud(cloud, p, to=f),
                               args.repeats)
            size = path.stat().st_size / 1e6
            if fmt == "mcap":
                from dreampcd.exports.foxglove_mcap import read_mcap_point_clouds

                r, _ = median_time(lambda p=path: read_mcap_point_clouds(p), args.repeats)
            else:
                r, _ = median_time(lambda p=path: load_any_point_cloud(p), args.repeats)
            print(f"{fmt:<8}{t * 1e3:>10.1f}{args.points / t / 1e6:>9.2f}{size:>8.1f}"
                  f"{t / ref:>10.1f}{r * 1e3:>10.1f}")
        if not args.no_html:
            from dreampcd.viz.viewer import write_view_html

            path = tmp / "view.html"
            t, _ = median_time(lambda: write_view_html(path, cloud, color="snr"),
                               max(1, args.repeats // 2))
            print(f"{'html':<8}{t * 1e3:>10.1f}{args.points / t / 1e6:>9.2f}"
                  f"{path.stat().st_size / 1e6:>8.1f}{t / ref:>10.1f}{'-':>10}")


if __name__ == "__main__":
    main()
