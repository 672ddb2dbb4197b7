"""Sweep the pipeline's decision settings on sequences, scored like the benchmark.

Meant for TRAINING sequences (choosing settings on test sequences would leak). For every
sequence the full pipeline runs once; at the benchmark's scored frames the accumulated cloud with
its fused probabilities is kept, and the output is rebuilt for every threshold with both SAA
rules of `PipelineConfig.saa_points` (`pipeline.core.output_cloud`): "confirmed" (SAA points
within `saa_confirm_radius_m` of a clean NCA point) and "outliers" (every SAA point that survives
statistical outlier removal, the default since 2026-12-13).
Then the w/o-RDM ablation runs once per DSP azimuth limit. Every output is scored with
`dreampcd.evaluation.protocol.score` against the benchmark's LiDAR reference (full settings).

    python scripts/sweep_decisions.py SEQ [SEQ ...] [--weights W] [--azimuths 80,70,60]

The figures of issue 7's closing note (2026-12-13) came from

    python scripts/sweep_decisions.py bench_full/sequences/train_room_101 \\
        bench_full/sequences/train_corridor_102 \\
        --weights src/dreampcd/rdm/weights/rdm_simulated.pt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from dreampcd.datasets import Sequence
from dreampcd.evaluation.benchmark import BenchmarkSettings
from dreampcd.evaluation.protocol import LidarReference, evaluation_frames, score
from dreampcd.pipeline import DreamPCD
from dreampcd.pipeline.core import output_cloud


def scored_frames(config, sequence, settings):
    """(frame, reference) at the benchmark's scored frames of one pipeline pass."""
    reference = LidarReference.from_sequence(sequence, settings.protocol)
    numbers = sequence.frame_numbers(config.horizontal_sensor)
    wanted = set(evaluation_frames(numbers, settings.protocol.n_frames).tolist())
    for frame in DreamPCD(config).run(sequence):
        if frame.frame_number in wanted:
            yield frame, reference.at(frame.time_s)


def mean_row(rows: list[tuple[float, float]]) -> str:
    cd = np.nanmean([r[0] for r in rows])
    return f"{cd:.3f} | {np.mean([r[1] for r in rows]):.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequences", type=Path, nargs="+")
    parser.add_argument("--weights", type=Path, default=None)
    parser.add_argument("--thresholds", default="0.2,0.3,0.35,0.4,0.45,0.5,0.55,0.6")
    parser.add_argument("--azimuths", default="80,70,60",
                        help="DSP azimuth limits (deg) for the w/o RDM rows")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    settings = BenchmarkSettings.default(quick=False, weights=args.weights)
    config = settings.pipeline.model_copy(update={"weights": args.weights})
    thresholds = [float(t) for t in args.thresholds.split(",")]
    sequences = [Sequence(path) for path in args.sequences]

    confirm: dict[float, list] = {t: [] for t in thresholds}
    outliers: dict[float, list] = {t: [] for t in thresholds}
    for seq in sequences:
        for frame, reference in scored_frames(config, seq, settings):
            for t in thresholds:
                for rows, rule in ((confirm, "confirmed"), (outliers, "outliers")):
                    out = output_cloud(frame.nca, frame.saa, t, rule, config)
                    row = score(out, reference, settings.protocol)
                    rows[t].append((row["cd"], row["fscore@0.2"]))
    print("| threshold | CD, SAA confirmed (m²) | F@0.2 | CD, SAA outlier-removed (m²) | F@0.2 |")
    print("|---|---:|---:|---:|---:|")
    for t in thresholds:
        print(f"| {t:g} | {mean_row(confirm[t])} | {mean_row(outliers[t])} |")

    print("\n| w/o RDM, DSP azimuth limit (deg) | CD (m²) | F@0.2 |\n|---|---:|---:|")
    for azimuth in (float(a) for a in args.azimuths.split(",")):
        dsp = config.point_cloud.model_copy(update={"fov_azimuth_deg": azimuth})
        ablation = config.model_copy(update={"without": ("rdm",), "point_cloud": dsp})
        rows = []
        for seq in sequences:
            for frame, reference in scored_frames(ablation, seq, settings):
                row = score(frame.output, reference, settings.protocol)
                rows.append((row["cd"], row["fscore@0.2"]))
        print(f"| {azimuth:g} | {mean_row(rows)} |")


if __name__ == "__main__":
    main()
