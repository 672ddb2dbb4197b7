"""Choose the benchmark's decision settings on its TRAINING sequences only (never on test ones).

For every CFAR false-alarm probability of the single-frame clouds (``--pfa``;
`PointCloudOptions.cfar_pfa`), SAA threshold (fraction of the image maximum;
`PipelineConfig.saa_threshold`), SAA reach (``--saa-range``, m;
`PipelineConfig.saa_max_range_m`), top of the SAA grid (``--saa-top``, m;
`PipelineConfig.saa_heights`) and horizontal half-angle of the SAA's field-of-view mask
(``--saa-fov``, degrees; the board elevation of `PipelineConfig.saa_fov_deg`, the vertical radar
lying on its side), and the cross-range half-angle of the training labels (``--label-angle``,
degrees; ``cross_range_deg`` of `labelled_network_inputs`, 0: the fixed radius), with the
benchmark's other pipeline settings: the RDM network
is trained exactly as the benchmark trains it (`fit_rdm`, on the pipeline's inputs without RDM,
`dreampcd.pipeline.labelled_network_inputs`) on four of the six training sequences of the full
benchmark, three fitted and the last validating. The other two, train_room_101 and
train_corridor_102, are held out (``--held-out``), and so are ``--validation N`` more sequences
of the training distribution, simulated for this (seeds 701, ...; `validation_plan`): the
benchmark's pipeline itself (`DreamPCD`: temporal fusion,
every point scored) runs on them, and they are scored like the benchmark (their scored frames,
`dreampcd.evaluation.protocol.score` against the LiDAR reference). Printed per setting: the
pipeline without RDM (statistical outlier removal of the NCA and of the SAA points), and with
the network at each decision threshold, its SAA points chosen by the network
(`saa_points="network"`, the default) or by outlier removal, and with the SAA cloud left out of
the network's input and of the output (data without a vertical radar); each of those without
the output rule's options, with the line-of-sight test (`PipelineConfig.line_of_sight`), with
it and the height clamp (`PipelineConfig.saa_height_clamp`), and with both and hole filling
from p 0.15 (`PipelineConfig.fill_threshold`); the last two need an SAA cloud.

    python scripts/sweep_decisions.py SEQUENCES_DIR [--pfa 1e-3,1e-2,3e-2]
        [--saa 0.35,0.05,0.01] [--saa-range 4,8] [--saa-top 2.5,3.5] [--saa-fov 20,30]
        [--label-angle 0,4]
        [--thresholds 0.3,0.35,0.4,0.5] [--frames N] [--held-out A,B] [--validation N]
        [--work DIR]

SEQUENCES_DIR holds the full benchmark's sequences (``scripts/run_benchmark.sh`` makes them).
The figures of docs/evaluation.md ("Decision settings") come from these options (``--pfa``
and ``--saa-range`` default to the benchmark's); about 45 min per setting on a 2-core CPU beside
other jobs (2026-12-17): 25-27 min to make the inputs and train, the rest the benchmark's
pipeline on the two held-out sequences.
The trained networks are kept in ``--work`` and reused by a rerun, which
then only reruns the held-out sequences.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from dreampcd.datasets import Sequence
from dreampcd.evaluation.benchmark import BenchmarkSettings
from dreampcd.evaluation.protocol import LidarReference, evaluation_frames, score
from dreampcd.evaluation.sequences import validation_plan
from dreampcd.evaluation.training import fit_rdm
from dreampcd.pipeline import DreamPCD, labelled_network_inputs
from dreampcd.pipeline.core import output_cloud
from dreampcd.rdm import Denoiser

HELD_OUT = ("train_room_101", "train_corridor_102")
FIT = ("train_room_103", "train_corridor_104", "train_corridor_106")
VALIDATE = "train_room_105"


# the output rule's options compared: label suffix, PipelineConfig fields
OPTIONS = (("", {"line_of_sight": False, "saa_height_clamp": False, "fill_threshold": None}),
           (", line of sight", {"line_of_sight": True, "saa_height_clamp": False,
                                "fill_threshold": None}),
           (", line of sight, height clamp", {"line_of_sight": True, "saa_height_clamp": True,
                                              "fill_threshold": None}),
           (", line of sight, height clamp, hole filling 0.15",
            {"line_of_sight": True, "saa_height_clamp": True, "fill_threshold": 0.15}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequences", type=Path)
    parser.add_argument("--saa", default="0.35,0.05,0.01")
    parser.add_argument("--saa-range", default=None, help="SAA reaches to try, m (comma list; "
                        "default: the benchmark's)")
    parser.add_argument("--pfa", default=None, help="CFAR false-alarm probabilities to try "
                        "(comma list; default: the benchmark's)")
    parser.add_argument("--saa-top", default=None, help="tops of the SAA grid to try, world "
                        "height in m (comma list; default: the benchmark's)")
    parser.add_argument("--saa-fov", default=None, help="horizontal half-angles of the SAA's "
                        "field-of-view mask to try, degrees (comma list; default: the "
                        "benchmark's)")
    parser.add_argument("--label-angle", default="0", help="cross-range half-angles of the "
                        "NCA points' training labels to try, degrees (comma list; 0: the "
                        "fixed radius of the benchmark)")
    parser.add_argument("--thresholds", default="0.3,0.35,0.4,0.5")
    parser.add_argument("--frames", type=int, default=None,
                        help="evenly spaced scored frames per held-out sequence, plus the last "
                        "(default: the benchmark's 9); more frames, less noise in the choice")
    parser.add_argument("--held-out", default=",".join(HELD_OUT), help="the held-out "
                        "training sequences scored (comma list; default: both)")
    parser.add_argument("--validation", type=int, default=0, help="simulate this many more "
                        "sequences of the training distribution under SEQUENCES_DIR "
                        "(`validation_plan`: validate_room_701, validate_corridor_702, ...; "
                        "no model trains on them) and score them too")
    parser.add_argument("--work", type=Path, default=Path("sweep_work"))
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    held_out = [n for n in args.held_out.split(",") if n]
    for item in validation_plan(args.validation):
        item.simulate(args.sequences, progress=False)
        held_out.append(item.name)
    settings = BenchmarkSettings.default(quick=False)
    thresholds = [float(t) for t in args.thresholds.split(",")]
    print("| CFAR pfa | SAA threshold | SAA reach (m) | SAA top (m) | SAA FoV (°) "
          "| label angle (°) | rule | CD (m²) | F@0.2 | precision | recall | points |")
    print("|---|---|---|---|---|---|---|---:|---:|---:|---:|---:|")
    base = settings.pipeline
    pfas = ([float(p) for p in args.pfa.split(",")] if args.pfa
            else [base.point_cloud.cfar_pfa])
    reaches = ([float(r) for r in args.saa_range.split(",")] if args.saa_range
               else [base.saa_max_range_m])
    tops = ([float(t) for t in args.saa_top.split(",")] if args.saa_top
            else [base.saa_heights[1]])
    fovs = ([float(f) for f in args.saa_fov.split(",")] if args.saa_fov
            else [base.saa_fov_deg[1]])
    angles = [float(a) for a in args.label_angle.split(",")]
    for pfa, saa_threshold, reach, top, fov, angle in (
            (p, float(s), r, t, f, a) for p in pfas for s in args.saa.split(",")
            for r in reaches for t in tops for f in fovs for a in angles):
        config = base.model_copy(update={
            "saa_threshold": saa_threshold, "saa_max_range_m": reach,
            "saa_heights": (base.saa_heights[0], top), "saa_fov_deg": (base.saa_fov_deg[0], fov),
            "point_cloud": base.point_cloud.model_copy(update={"cfar_pfa": pfa})})
        path = args.work / (f"rdm_pfa{pfa:g}_saa{saa_threshold:g}_reach{reach:g}"
                            + (f"_top{top:g}" if top != base.saa_heights[1] else "")
                            + (f"_fov{fov:g}" if fov != base.saa_fov_deg[1] else "")
                            + (f"_label{angle:g}" if angle else "") + ".pt")
        trained = path.is_file()
        if not trained:
            clouds = {name: labelled_network_inputs(Sequence(args.sequences / name), config,
                                                    cross_range_deg=angle)
                      for name in (*FIT, VALIDATE)}
            fit_rdm([clouds[n] for n in FIT], clouds[VALIDATE], path, settings.training,
                    progress=False)
        model = Denoiser.load(path, device="cpu")
        rows: dict[str, list] = {}
        for name in held_out:
            seq = Sequence(args.sequences / name)
            reference = LidarReference.from_sequence(seq, settings.protocol)
            frames = evaluation_frames(seq.frame_numbers(config.horizontal_sensor),
                                       args.frames or settings.protocol.n_frames)
            # the benchmark's pipeline itself (fusion, every point scored); one run per
            # input, every threshold applied to the probabilities it gives
            for without, rules in ((("rdm",), ()), ((), ("network", "outliers")),
                                   (("saa",), ("network",))):
                run = DreamPCD(config.model_copy(update={"without": without}),
                               denoiser=model).run(seq, stop=int(frames[-1]) + 1)
                for frame in (f for f in run if f.frame_number in frames):
                    ref = reference.at(frame.time_s)
                    if not rules:
                        rows.setdefault("w/o RDM (outlier removal)", []).append(
                            score(frame.output, ref, settings.protocol))
                    for t in thresholds:
                        # the clamp and hole filling need an SAA cloud: with the SAA left
                        # out their rows would repeat the line-of-sight row
                        for rule, (suffix, options) in (
                                (r, o) for r in rules for o in OPTIONS
                                if not (without and (o[1]["saa_height_clamp"]
                                                     or o[1]["fill_threshold"]))):
                            label = (f"RDM {t:g}, SAA left out" if without else
                                     f"RDM {t:g}, SAA points by {rule}") + suffix
                            rule_config = config.model_copy(update=options)
                            rows.setdefault(label, []).append(score(
                                output_cloud(frame.nca, frame.saa, t, rule, rule_config), ref,
                                settings.protocol))
        for label, scored in rows.items():
            def mean(key, scored=scored):
                return np.nanmean([np.nan if r[key] is None else r[key] for r in scored])
            print(f"| {pfa:g} | {saa_threshold:g} | {reach:g} | {top:g} | {fov:g} | {angle:g} "
                  f"| {label} "
                  f"| {mean('cd'):.3f} "
                  f"| {mean('fscore@0.2'):.3f} | {mean('precision@0.2'):.2f} "
                  f"| {mean('recall@0.2'):.3f} | {mean('n_output'):.0f} |", flush=True)


if __name__ == "__main__":
    main()
