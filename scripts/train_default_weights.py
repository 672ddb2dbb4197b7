"""Recipe of the shipped RDM weights ``src/dreampcd/rdm/weights/rdm_default.pt``.

Two files are shipped, because the clean-point prior of real and simulated data differs too
much for one decision threshold (about 4 % clean in the real sample, about 80 % in simulated
rooms):

- ``rdm_default.pt`` (default): trained on the training part of the real RadarEyes sample only
  (the only labelled real data the project holds; spatial split below, so the held-out real
  figures of ``docs/rdm.md`` are honest; ``scripts/evaluate_rdm.py`` uses the same split),
  calibrated on that part.
- ``rdm_simulated.pt`` (``--simulated``; used by the demo and the benchmark on simulated data):
  trained on the same real part plus simulated sequences (``SIM_SEQUENCES``: 16 rooms and
  corridors, scene, seed; 4 s each), each simulated, run through the pipeline without RDM
  (`dreampcd.pipeline.write_network_inputs`, the pipeline's default settings; the inputs are
  remade when those defaults change) so that the network trains on exactly the clouds it sees
  in `DreamPCD`, and labelled from its LiDAR (`label_sequence`); validated and calibrated on the
  last simulated sequence. Simulated clouds hold a few hundred points, so training samples are
  drawn without repeated points (``small_clouds="shrink"``). The seeds differ from those of the
  demo (7) and of the benchmark sets.

Split (world frame of the sample, metres): test x >= SPLIT_X + GAP/2; training part
x < SPLIT_X - GAP/2, divided into the fit region y < VAL_Y - GAP/2 (all 61 accumulated frames)
and the validation region y >= VAL_Y + GAP/2 (last frame; early stopping and the decision
calibration).

    python scripts/train_default_weights.py [--data DIR] [--out PATH] [--work DIR] [--threads 1]

Deterministic on CPU for the fixed seed and thread count; the resume file
``<work>/rdm_saa.last.pt`` lets an interrupted run continue (``--resume``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dreampcd._io import atomic_write_text
from dreampcd.rdm.data import LabelledCloud, load_labelled_clouds
from dreampcd.rdm.features import FeatureConfig
from dreampcd.rdm.model import RDMConfig
from dreampcd.rdm.train import recipe

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "data" / "radareyes-sample"
DEFAULT_OUT = ROOT / "src" / "dreampcd" / "rdm" / "weights" / "rdm_default.pt"
SPLIT_X = 6.0
VAL_Y = 6.5
GAP = 0.5
SEED = 0
# the last one validates and calibrates; the others are fitted
SIM_SEQUENCES = (("room", 111), ("corridor", 112),
                 *(("room" if seed % 2 == 0 else "corridor", seed) for seed in range(114, 128)),
                 ("room", 113))
SIM_SECONDS = 4.0
SIM_NAME = "pipeline"


MODEL = RDMConfig()  # k = 20, EdgeConv widths (64, 64, 64), global 256, head (128, 64)


def region(cloud: LabelledCloud, x_lo=-np.inf, x_hi=np.inf, y_lo=-np.inf, y_hi=np.inf
           ) -> LabelledCloud:
    """The NCA and SAA points of a cloud inside an axis-aligned xy box (world metres)."""
    def mask(c):
        x, y = c.xyz[:, 0], c.xyz[:, 1]
        return (x >= x_lo) & (x < x_hi) & (y >= y_lo) & (y < y_hi)

    return cloud.crop(mask(cloud.nca), mask(cloud.saa) if cloud.saa is not None else None)


def split_sample(data: Path = DEFAULT_DATA):
    """``(all clouds, fit clouds, validation cloud, training-part clouds, test cloud)``."""
    half = GAP / 2
    clouds = load_labelled_clouds(data)
    train_part = [region(c, x_hi=SPLIT_X - half) for c in clouds]
    fit = [region(c, y_hi=VAL_Y - half) for c in train_part]
    val = region(train_part[-1], y_lo=VAL_Y + half)
    test = region(clouds[-1], x_lo=SPLIT_X + half)
    return clouds, fit, val, train_part, test


def simulated_clouds(work: Path, threads: int = 1) -> list[list[LabelledCloud]]:
    """The labelled network inputs of every simulated sequence (made once, then reused)."""
    from dreampcd.pipeline import PipelineConfig, write_network_inputs
    from dreampcd.rdm.labels import label_sequence
    from dreampcd.sim import simulate_sequence

    # the inputs are remade whenever the pipeline's defaults (which shape them) change
    stamp = PipelineConfig().model_dump_json() + "\n"
    out = []
    for scene, seed in SIM_SEQUENCES:
        path = simulate_sequence(work / f"{scene}_{seed}", scene, seed=seed,
                                 seconds=SIM_SECONDS, workers=max(1, threads), progress=False)
        done = path / f"azi_pcd_{SIM_NAME}_accumulated" / ".labelled"
        if not done.is_file() or done.read_text() != stamp:
            write_network_inputs(path, name=SIM_NAME, progress=False)
            label_sequence(path, name=SIM_NAME, progress=False)
            atomic_write_text(done, stamp)
        out.append(load_labelled_clouds(path, name=SIM_NAME))
    return out


def ship(checkpoint: Path, out: Path, calibration: LabelledCloud | list[LabelledCloud] | None
         = None) -> None:
    """Copy a trained checkpoint to ``out`` (no resume state); with ``calibration``, re-tune the
    decision offset on that labelled cloud (best clean F1 of the raw probabilities).

    The shipped weights are calibrated on the whole training part of the last frame: the
    validation region alone (48 clean points) gives raw probabilities far below those of the
    rest of the scene, and its threshold kept almost every point (see docs/rdm.md).
    """
    from dreampcd.rdm.checkpoint import read_checkpoint, save_checkpoint
    from dreampcd.rdm.inference import Denoiser
    from dreampcd.rdm.metrics import best_f1_threshold

    data = read_checkpoint(checkpoint)
    data.pop("training_state", None)
    for key in ("format", "format_version", "dreampcd_version"):
        data.pop(key)
    if calibration is not None:
        clouds = calibration if isinstance(calibration, list) else [calibration]
        model = Denoiser.load(checkpoint, device="cpu")
        raw = np.concatenate([model.predict(c.nca, c.saa, calibrated=False) for c in clouds])
        labels = np.concatenate([c.labels for c in clouds])
        thr, f1 = best_f1_threshold(raw, labels > 0.5)
        thr = float(np.clip(thr, 1e-6, 1 - 1e-6))
        data["threshold"] = thr
        data["logit_offset"] = float(np.log(thr / (1 - thr)))
        data["calibration"] = {"cloud": [c.name for c in clouds],
                               "raw_threshold": thr, "f1": f1}
    save_checkpoint(out, data)


def main(argv: list[str] | None = None) -> int:
    import torch

    from dreampcd.rdm.train import train

    ap = argparse.ArgumentParser(description="train the shipped RDM weights")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="real sample folder")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="weights file to write")
    ap.add_argument("--epochs", type=int, default=12)
    ap.add_argument("--steps", type=int, default=16)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--work", type=Path, default=Path("rdm_train_work"),
                    help="folder for the training checkpoint and its resume file")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted run")
    ap.add_argument("--simulated", action="store_true",
                    help="train rdm_simulated.pt (real training part + simulated sequences)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    _, fit, val, train_part, _ = split_sample(args.data)
    val_clouds, calibration = [val], train_part[-1]
    work = args.work / "rdm_saa.pt"
    if args.simulated:
        *sim_fit, sim_val = simulated_clouds(args.work / "simulated", args.threads)
        fit = fit + [c for clouds in sim_fit for c in clouds]
        val_clouds, calibration = [val, sim_val[-1]], sim_val[-1]
        work = args.work / "rdm_simulated.pt"
        if args.out == DEFAULT_OUT:
            args.out = DEFAULT_OUT.with_name("rdm_simulated.pt")
    config = recipe(args.epochs, args.steps, args.threads,
                    "shrink" if args.simulated else "repeat", SEED)
    metrics = train(fit, val_clouds, work, config, MODEL,
                    FeatureConfig(use_saa=True), resume=args.resume)
    ship(work, args.out, calibration)
    size = args.out.stat().st_size / 1e6
    print(f"{args.out}: {size:.2f} MB, best epoch {metrics['best'].get('epoch')}, "
          f"validation F1 {metrics['best'].get('val_f1', float('nan')):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
