"""The ``dreampcd`` command.

Each command is a thin typer wrapper: it parses options and imports the stage that does the work
inside its body, so that ``dreampcd --help`` and light commands start fast (no torch import).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(
    name="dreampcd",
    help="Dense, clean 3D point clouds from low-cost mmWave FMCW radar (DREAM-PCD).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()


@app.callback()
def main() -> None:
    """Dense, clean 3D point clouds from low-cost mmWave FMCW radar (DREAM-PCD)."""

ConfigOption = Annotated[
    Path | None, typer.Option("--config", help="Radar configuration YAML file.", exists=False)
]
PresetOption = Annotated[
    str | None,
    typer.Option("--preset", help="Radar preset: radareyes-horizontal, radareyes-vertical, "
                                  "coloradar."),
]


def _fail(exc: Exception) -> None:
    console.print(f"[bold red]error:[/bold red] {exc}")
    raise typer.Exit(code=2)


THREADS_HELP = ("Torch CPU threads (default: torch's choice, all cores; use 1 per job when "
                "several jobs share the machine).")


def _set_threads(threads: int | None) -> None:
    """``torch.set_num_threads(threads)`` (nothing for None); refuses a count below 1."""
    if threads is None:
        return
    if threads < 1:
        raise typer.BadParameter("--threads must be >= 1")
    import torch

    torch.set_num_threads(threads)


def _radar_config(config: Path | None, preset: str | None):
    from dreampcd.radar import load_config

    return load_config(config, preset)


@app.command()
def info(config: ConfigOption = None, preset: PresetOption = None) -> None:
    """Print a radar configuration and its derived resolutions."""
    from dreampcd.errors import DreamPCDError

    try:
        cfg = _radar_config(config, preset)
    except DreamPCDError as exc:
        _fail(exc)
    table = Table(title=f"radar configuration: {cfg.name}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for key, value in cfg.model_dump().items():
        table.add_row(key, str(value))
    table.add_section()
    for key, value in cfg.derived().items():
        table.add_row(key, f"{value:.6g}")
    console.print(table)


@app.command()
def accumulate(
    sequence: Annotated[Path, typer.Argument(help="RadarEyes sequence folder (raw ADC + poses).")],
    window: Annotated[str, typer.Option(
        "--window", help="Frames kept: 'all', a frame count (e.g. 30) or seconds (e.g. 2.5s).")
    ] = "all",
    out: Annotated[Path | None, typer.Option(
        "--out", help="Folder that receives azi_pcd_<name>_accumulated/ (default: the "
                      "sequence folder).")] = None,
    max_points: Annotated[int, typer.Option(
        "--max-points", help="Cap on accumulated points, random subsampling past it as in "
                             "RadarEyes (0: no cap).")] = 20000,
    voxel: Annotated[float | None, typer.Option(
        "--voxel", help="Voxel edge in metres: keep the strongest (SNR) point per voxel of "
                        "each written cloud.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the cap's subsampling.")] = 0,
    name: Annotated[str, typer.Option(
        "--name", help="Output folder name part: azi_pcd_<name>_accumulated.")] = "dreampcd",
    sensor: Annotated[str, typer.Option(
        "--sensor", help="Radar folder of the sequence to accumulate.")] = "1843_azi",
    options: Annotated[Path | None, typer.Option(
        "--options", help="YAML file of single-frame point-cloud options "
                          "(dreampcd.dsp.PointCloudOptions fields).")] = None,
    clamp_poses: Annotated[bool, typer.Option(
        "--clamp-poses", help="Hold the first/last pose for frames outside the pose "
                              "trajectory instead of failing.")] = False,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Recompute every frame instead of resuming.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Non-coherent accumulation (NCA) of a sequence's radar frames into world-frame clouds.

    Writes one RadarEyes 10-column cloud per frame, atomically; rerunning resumes after the
    last frame written (exactly, from a saved state).
    """
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.dsp.command import load_options
        from dreampcd.nca.sequence import accumulate_sequence, parse_window

        window_frames, window_s = parse_window(window)
        if max_points < 0:
            raise typer.BadParameter("--max-points must be >= 0")
        summary = accumulate_sequence(
            sequence, out, sensor=sensor, window_frames=window_frames, window_s=window_s,
            max_points=max_points or None, voxel_size=voxel, seed=seed, name=name,
            options=load_options(options), clamp_poses=clamp_poses,
            overwrite=overwrite, progress=not quiet)
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{summary.folder}: {summary.frames_written} frames written, "
                  f"{summary.frames_skipped} already done, last cloud {summary.points_last} "
                  f"points ({summary.seconds:.1f} s)")


@app.command()
def view(
    source: Annotated[Path, typer.Argument(
        help="A point-cloud file (.ply, .csv, RadarEyes .bin, .pcd, .las/.laz), a folder of "
             "frame_N.bin processed clouds, or a RadarEyes sequence folder (its last "
             "accumulated clouds and the radar trajectory).")],
    out: Annotated[Path, typer.Option(
        "--out", help="The HTML page to write (self-contained, opens offline).")
    ] = Path("view.html"),
    color: Annotated[str, typer.Option(
        "--color", help="Point colours: height, probability, label, snr or intensity.")
    ] = "height",
    lidar: Annotated[Path | None, typer.Option(
        "--lidar", help="LiDAR cloud to overlay: a cloud file, a sequence's "
                        "Lidar_pcd/frame_N.bin (moved to the world frame with its pose) or "
                        "groundtruth/scene_points.bin.")] = None,
    max_points: Annotated[int, typer.Option(
        "--max-points", help="Most points drawn per layer; larger layers are randomly "
                             "decimated (seeded).")] = 200_000,
    no_trajectory: Annotated[bool, typer.Option(
        "--no-trajectory", help="Do not draw the radar trajectory of a sequence.")] = False,
) -> None:
    """Write an interactive 3D HTML view (orbit, zoom, legend, colour bar) of radar clouds."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.viz.commands import run_view

        if max_points < 1:
            raise typer.BadParameter("--max-points must be >= 1")
        lines = run_view(source, out, color=color, lidar=lidar, max_points=max_points,
                         trajectory=not no_trajectory)
    except DreamPCDError as exc:
        _fail(exc)
    for line in lines:
        console.print(line, soft_wrap=True)


@app.command()
def inspect(
    out: Annotated[Path, typer.Option(
        "--out", help="Folder for range_profile.png, range_doppler.png, angle_spectrum.png, "
                      "birds_eye.png and points.ply.")] = Path("inspect"),
    config: ConfigOption = None,
    preset: PresetOption = None,
    adc: Annotated[Path | None, typer.Option(
        "--adc", help="Raw ADC capture: a file or folder in the --format layout.")] = None,
    adc_format: Annotated[str | None, typer.Option(
        "--format", help="ADC layout of --adc: dca1000, radareyes, coloradar or npy.")] = None,
    frame: Annotated[int | None, typer.Option(
        "--frame", help="Frame number as the capture numbers them (frame_N.bin: N; DCA1000: "
                        "0-based); with --example the 0-based index. Default: the first.")
    ] = None,
    example: Annotated[bool, typer.Option(
        "--example", help="Use the built-in example capture (six point targets) instead of "
                          "--adc; --preset/--config optional.")] = False,
    options: Annotated[Path | None, typer.Option(
        "--options", help="YAML file of single-frame point-cloud options "
                          "(dreampcd.dsp.PointCloudOptions fields).")] = None,
    reader_option: Annotated[list[str] | None, typer.Option(
        "--reader-option", help="Reader option KEY=VALUE, repeatable (e.g. lanes=4 for "
                                "dca1000, axes=sample,loop,rx,tx for npy).")] = None,
) -> None:
    """PNG figures of one radar frame (range profile, range-Doppler map, angle spectrum, BEV).

    The range-Doppler map shows the CFAR detections; the angle spectrum is that of the
    strongest detection; the bird's-eye view shows the frame's point cloud (also written as
    points.ply).
    """
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.dsp.command import load_options
        from dreampcd.viz.commands import parse_reader_options, run_inspect

        cfg = (_radar_config(config, preset)
               if (config is not None or preset is not None or not example) else None)
        analysis, paths = run_inspect(
            out, config=cfg, adc=adc, adc_format=adc_format, frame=frame, example=example,
            options=load_options(options),
            reader_options=parse_reader_options(reader_option))
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{len(analysis.detections)} CFAR detections, {len(analysis.cloud)} points")
    for path in paths.values():
        console.print(str(path), soft_wrap=True)


@app.command()
def export(
    source: Annotated[Path, typer.Argument(
        help="Point-cloud file (.ply, .csv, RadarEyes .bin, .pcd, .las/.laz); for --to mcap "
             "also a sequence folder or a processed-cloud folder (one message per frame).")],
    out: Annotated[Path, typer.Argument(help="The file to write.")],
    to: Annotated[str, typer.Option(
        "--to", help="Output format: ply, pcd, las, laz or mcap (Foxglove PointCloud).")
    ] = "pcd",
    las_scale: Annotated[float, typer.Option(
        "--las-scale", help="LAS/LAZ coordinate quantum in metres.")] = 1e-4,
    time_s: Annotated[float, typer.Option(
        "--time", help="MCAP message time of a single cloud, seconds (>= 0).")] = 0.0,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Export a point cloud to a standard format (PLY, PCD, LAS/LAZ, MCAP)."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.exports.command import run_export

        lines = run_export(source, to, out, las_scale_m=las_scale, time_s=time_s,
                           progress=not quiet)
    except DreamPCDError as exc:
        _fail(exc)
    for line in lines:
        console.print(line, soft_wrap=True)


@app.command()
def metrics(
    output: Annotated[Path, typer.Argument(
        help="Reconstructed cloud (.ply, .csv, RadarEyes .bin).")],
    reference: Annotated[Path, typer.Argument(
        help="Reference cloud, e.g. the LiDAR map, in the same frame (.ply, .csv, .bin).")],
    threshold: Annotated[list[float] | None, typer.Option(
        "--threshold", help="F-score distance threshold in metres; repeat for several "
                            "(default 0.1, 0.2, 0.3).")] = None,
    emd_points: Annotated[int, typer.Option(
        "--emd-points", help="Subsample each cloud to at most this many points for EMD.")
    ] = 2048,
    emd_method: Annotated[str, typer.Option(
        "--emd-method", help="EMD solver: exact (network simplex) or sinkhorn (entropic, for "
                             "large --emd-points).")] = "exact",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the EMD subsampling.")] = 0,
    drop_nonfinite: Annotated[bool, typer.Option(
        "--drop-nonfinite", help="Ignore points with NaN/infinite coordinates instead of "
                                 "failing.")] = False,
    json_out: Annotated[Path | None, typer.Option(
        "--json", help="Also write the metrics to this JSON file.")] = None,
) -> None:
    """Chamfer distance, EMD and F-score of a cloud against a reference (the paper's metrics)."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.metrics.files import evaluate_files

        if emd_method not in ("exact", "sinkhorn"):
            raise typer.BadParameter("--emd-method must be exact or sinkhorn")
        result = evaluate_files(output, reference, threshold or (0.1, 0.2, 0.3), emd_points,
                                seed, emd_method, drop_nonfinite, json_out)
    except DreamPCDError as exc:
        _fail(exc)
    table = Table(title=f"{output.name} vs {reference.name}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in result.as_row().items():
        table.add_row(key, f"{value:.6g}" if isinstance(value, float) else str(value))
    console.print(table)
    if result.reason:
        console.print(f"[yellow]metrics undefined:[/yellow] {result.reason}")


@app.command()
def pcd(
    config: ConfigOption = None,
    preset: PresetOption = None,
    example: Annotated[bool, typer.Option(
        "--example", help="Use the built-in example capture (synthetic point targets, "
                          "radareyes-horizontal preset); no --adc needed.")] = False,
    adc: Annotated[Path | None, typer.Option(
        "--adc", help="Raw capture: a file or a folder of frame_N.bin files.")] = None,
    fmt: Annotated[str | None, typer.Option(
        "--format", help="ADC format: dca1000, radareyes, coloradar or npy.")] = None,
    out: Annotated[Path, typer.Option(
        "--out", help="Output: .ply or .bin (one <stem>_<frame> file per frame beside it) or "
                      ".csv (one file with a frame column).")] = Path("pcd.ply"),
    frames: Annotated[str | None, typer.Option(
        "--frames", help="Frame numbers START:STOP (STOP excluded, either may be empty) or "
                         "one number.")] = None,
    aoa: Annotated[str | None, typer.Option(
        "--aoa", help="Angle estimator: fft (default), capon or music.")] = None,
    cfar: Annotated[str | None, typer.Option(
        "--cfar", help="CFAR detector: ca (default), go, so or os.")] = None,
    pfa: Annotated[float | None, typer.Option(
        "--pfa", help="CFAR design false-alarm probability (default 1e-5).")] = None,
    options: Annotated[Path | None, typer.Option(
        "--options", help="YAML file of point-cloud options (dreampcd.dsp.PointCloudOptions "
                          "fields); command-line options override it.")] = None,
    axes: Annotated[str | None, typer.Option(
        "--axes", help="npy only: the file's axis order, e.g. sample,loop,rx,tx.")] = None,
    lanes: Annotated[int | None, typer.Option(
        "--lanes", help="dca1000 only: LVDS lanes, 2 or 4.")] = None,
    iq_swap: Annotated[bool, typer.Option(
        "--iq-swap", help="dca1000 only: the capture stores Q before I.")] = False,
    drop_partial: Annotated[bool, typer.Option(
        "--drop-partial", help="dca1000 only: drop a partial last frame with a warning.")
    ] = False,
    example_frames: Annotated[int, typer.Option(
        "--example-frames", help="Number of frames of the built-in example capture.")] = 5,
    skip_existing: Annotated[bool, typer.Option(
        "--skip-existing", help="Resume: keep per-frame files that already exist.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar or table.")] = False,
) -> None:
    """Single-frame radar point clouds (range/Doppler FFT, CFAR, angle FFT) from raw ADC."""
    from dreampcd.errors import ConfigError, DreamPCDError

    try:
        from dreampcd.dsp.command import load_options, parse_frames, run_pcd

        if example:
            if adc is not None or config is not None or preset is not None:
                raise ConfigError("--example brings its own capture and configuration; do not "
                                  "combine it with --adc, --config or --preset")
            from dreampcd.radar.example import example_capture

            capture = example_capture(n_frames=example_frames)
            source = f"built-in example capture ({example_frames} frames)"
        else:
            if adc is None or fmt is None:
                raise ConfigError("give --adc PATH and --format FORMAT (or --example)")
            from dreampcd.radar.readers import open_capture

            reader_options = {"axes": axes, "lanes": lanes,
                              "iq_swap": iq_swap or None, "drop_partial": drop_partial or None}
            capture = open_capture(adc, _radar_config(config, preset), fmt,
                                   **{k: v for k, v in reader_options.items() if v is not None})
            source = f"{adc} ({fmt}, {len(capture)} frames)"
        opts = load_options(options, aoa=aoa, cfar=cfar, cfar_pfa=pfa)
        summary = run_pcd(capture, out, opts, parse_frames(frames), skip_existing=skip_existing,
                          progress=not quiet, console=console)
    except DreamPCDError as exc:
        _fail(exc)
    if quiet:
        return
    table = Table(title=f"point clouds from {source}")
    table.add_column("frame", justify="right")
    table.add_column("points", justify="right")
    table.add_column("file")
    rows = list(zip(summary.frame_numbers, summary.points, summary.files, strict=True))
    shown = rows if len(rows) <= 12 else rows[:6] + [None] + rows[-5:]
    for row in shown:
        if row is None:
            table.add_row("...", "...", f"({len(rows) - 11} more)")
        else:
            table.add_row(str(row[0]), str(row[1]), str(row[2]))
    console.print(table)
    total = sum(summary.points)
    skipped = f", {len(summary.skipped)} already written" if summary.skipped else ""
    console.print(f"{len(rows)} frames, {total} points written to "
                  f"{out if out.suffix.lower() == '.csv' else out.parent}{skipped} "
                  f"({summary.seconds:.2f} s)")


@app.command()
def saa(
    sequence: Annotated[Path, typer.Argument(help="RadarEyes sequence folder (1843_ele raw ADC "
                                                  "+ poses).")],
    voxel: Annotated[float, typer.Option("--voxel", help="Voxel edge in metres.")] = 0.02,
    bounds: Annotated[str | None, typer.Option(
        "--bounds", help="World grid xmin,xmax,ymin,ymax,zmin,zmax in metres (default: what "
                         "the trajectory's FoV reaches out to --max-range).")] = None,
    device: Annotated[str, typer.Option(
        "--device", help="Torch device of the back-projection: cpu or cuda.")] = "cpu",
    compile_kernel: Annotated[bool, typer.Option(
        "--compile", help="Fuse the back-projection kernel with torch.compile (about 1.6x "
                          "faster on CPU after a one-off compilation of ~12 s, 2 s cached).")
    ] = False,
    threads: Annotated[int | None, typer.Option("--threads", help=THREADS_HELP)] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Folder that receives ele_coherent_accumulated/ (default: the sequence "
                      "folder).")] = None,
    every: Annotated[str, typer.Option(
        "--every", help="Output times: 'azi' (each frame of the horizontal radar, named by "
                        "its number) or a stride N of vertical frames.")] = "azi",
    max_range: Annotated[float, typer.Option(
        "--max-range", help="FoV maximum range in metres.")] = 5.0,
    fov_azimuth: Annotated[float, typer.Option(
        "--fov-azimuth", help="FoV half-angle in the board's azimuth, degrees.")] = 50.0,
    fov_elevation: Annotated[float, typer.Option(
        "--fov-elevation", help="FoV half-angle in the board's elevation, degrees.")] = 20.0,
    method: Annotated[str, typer.Option(
        "--method", help="Voxel threshold: relative (to the maximum), absolute or cfar.")
    ] = "relative",
    threshold: Annotated[float, typer.Option(
        "--threshold", help="Threshold value (fraction of the maximum, magnitude, or CFAR "
                            "power ratio).")] = 0.4,
    step: Annotated[float | None, typer.Option(
        "--step", help="Aperture resampling step in metres (default a quarter "
                       "wavelength).")] = None,
    oversample: Annotated[int, typer.Option(
        "--oversample", help="Range FFT zero-padding factor (>= 2).")] = 4,
    checkpoint_every: Annotated[int, typer.Option(
        "--checkpoint-every", help="Save the resume state every N outputs.")] = 10,
    sensor: Annotated[str, typer.Option(
        "--sensor", help="Radar folder of the sequence to process.")] = "1843_ele",
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Start again instead of resuming.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Synthetic aperture accumulation (SAA): MIMO back-projection of the vertical radar's
    chirps onto a world voxel grid, thresholded into ele_coherent_accumulated clouds.

    Causal and resumable: rerunning continues from the last saved state.
    """
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.saa import FieldOfView, ThresholdOptions, VoxelGrid
        from dreampcd.saa.sequence import SAAOptions, saa_sequence

        grid_bounds = VoxelGrid.parse_bounds(bounds, voxel).bounds if bounds else None
        _set_threads(threads)
        opts = SAAOptions(
            voxel_size=voxel, bounds=grid_bounds, oversample=oversample, step_m=step,
            fov=FieldOfView(fov_azimuth, fov_elevation, 0.1, max_range),
            threshold=ThresholdOptions(method, threshold),
            every=every, checkpoint_every=checkpoint_every)
        summary = saa_sequence(sequence, out, sensor=sensor, options=opts, device=device,
                               compile=compile_kernel, overwrite=overwrite, progress=not quiet)
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{summary.folder}: {summary.outputs_written} clouds written, "
                  f"{summary.frames_processed} frames processed "
                  f"({summary.frames_resumed} already done, "
                  f"{summary.frames_outside_trajectory} outside the poses), "
                  f"{summary.aperture_positions} aperture positions, grid {summary.grid_shape}, "
                  f"last cloud {summary.points_last} points ({summary.seconds:.1f} s)")


@app.command()
def label(
    sequence: Annotated[Path, typer.Argument(help="RadarEyes sequence folder with LiDAR frames, "
                                                  "poses and accumulated clouds.")],
    radius: Annotated[float | None, typer.Option(
        "--radius", help="Neighbourhood radius in metres (default: two range bins of the "
                         "horizontal radar, 0.25 m for the RadarEyes preset).")] = None,
    name: Annotated[str | None, typer.Option(
        "--name", help="Which azi_pcd_<name>_accumulated folder (needed when several).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Label accumulated radar points clean/noise from LiDAR (in place, atomically).

    A point is clean when a LiDAR point (all LiDAR frames up to the cloud's frame time, moved to
    the world) lies within the radius.
    """
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.rdm.labels import label_sequence

        counts = label_sequence(sequence, radius, name, progress=not quiet)
    except DreamPCDError as exc:
        _fail(exc)
    share = counts["clean"] / max(counts["points"], 1)
    console.print(f"{sequence}: labelled {counts['frames']} clouds, {counts['points']} points, "
                  f"{counts['clean']} clean ({100 * share:.1f} %)")


@app.command()
def train(
    data: Annotated[list[Path], typer.Option(
        "--data", help="Training sequence folder with labelled accumulated clouds (or a folder "
                       "of such sequences); repeat for several.")],
    out: Annotated[Path, typer.Option("--out", help="Checkpoint to write (best model).")],
    val: Annotated[list[Path] | None, typer.Option(
        "--val", help="Validation sequence folder (early stopping, threshold); repeatable.")
    ] = None,
    val_frames: Annotated[int, typer.Option(
        "--val-frames", help="Last frames of each validation sequence to score.")] = 1,
    epochs: Annotated[int, typer.Option("--epochs", help="Maximum epochs.")] = 40,
    steps: Annotated[int, typer.Option("--steps", help="Optimisation steps per epoch.")] = 32,
    points: Annotated[int, typer.Option(
        "--points", help="Points per training sample (and per inference tile).")] = 1024,
    batch: Annotated[int, typer.Option("--batch", help="Samples per step.")] = 4,
    optimizer: Annotated[str, typer.Option("--optimizer", help="adamw or sgd.")] = "adamw",
    lr: Annotated[float, typer.Option("--lr", help="Peak learning rate (SGDR).")] = 2e-3,
    restart: Annotated[int, typer.Option(
        "--restart", help="Epochs of the first SGDR cosine cycle.")] = 10,
    loss: Annotated[str, typer.Option("--loss", help="focal (alpha 0.25, gamma 2) or bce.")
                    ] = "focal",
    patience: Annotated[int, typer.Option(
        "--patience", help="Early stopping: epochs without a better validation F1.")] = 10,
    nca_only: Annotated[bool, typer.Option(
        "--nca-only", help="Do not use the SAA cloud as input.")] = False,
    classify_saa: Annotated[bool, typer.Option(
        "--classify-saa", help="Also classify the SAA points (their labels must be in the "
                               "ele_coherent_accumulated files), as in the paper.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    threads: Annotated[int | None, typer.Option("--threads", help="CPU threads.")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue from <out>.last.pt.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Train the RDM denoising network on labelled accumulated clouds."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.rdm.commands import train_from_folders

        metrics = train_from_folders(
            data, val or [], out, val_frames=val_frames, use_saa=not nca_only,
            classify_saa=classify_saa, resume=resume,
            progress=not quiet, epochs=epochs, steps_per_epoch=steps, n_points=points,
            batch_size=batch, optimizer=optimizer, lr=lr, restart_epochs=restart, loss=loss,
            patience=patience, seed=seed, threads=threads)
    except (DreamPCDError, ValueError) as exc:
        _fail(exc)
    best = metrics.get("best", {})
    console.print(f"{out}: {len(metrics['history'])} epochs, best epoch {best.get('epoch')}, "
                  f"validation F1 {best.get('val_f1', float('nan')):.3f}")


@app.command()
def denoise(
    nca_file: Annotated[Path, typer.Argument(help="NCA cloud: RadarEyes 10-column .bin, .ply or "
                                                  ".csv (doppler, snr, snr_angle attributes).")],
    out: Annotated[Path, typer.Option(
        "--out", help="Output cloud (.csv, .ply, or .bin = 10 RadarEyes columns + probability "
                      "+ clean).")],
    saa: Annotated[Path | None, typer.Option(
        "--saa", help="SAA cloud in the same frame: RadarEyes 5-column .bin, .ply or .csv.")
    ] = None,
    weights: Annotated[Path | None, typer.Option(
        "--weights", help="Checkpoint (default: the shipped weights).")] = None,
    threshold: Annotated[float, typer.Option(
        "--threshold", help="Points with probability >= this are clean.")] = 0.5,
    passes: Annotated[int, typer.Option(
        "--passes", help="Random tilings averaged (each covers every point).")] = 1,
    device: Annotated[str | None, typer.Option(
        "--device", help="cpu or cuda (default: cuda when available).")] = None,
) -> None:
    """Score every point of an NCA cloud as clean or noise with the RDM network."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.rdm.commands import denoise_file

        counts = denoise_file(nca_file, out, saa, weights, threshold, passes, device)
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{out}: {counts['points']} points, {counts['clean']} clean")


@app.command()
def process(
    dataset: Annotated[Path, typer.Argument(
        help="A RadarEyes sequence folder, or a folder of sequences (searched 4 levels deep).")],
    steps: Annotated[str, typer.Option(
        "--steps", help="Comma-separated steps: pcd, accumulate, saa, label (run in dependency "
                        "order per sequence; label after accumulate and saa).")
    ] = "pcd,accumulate,saa,label",
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a running Dask scheduler, e.g. tcp://host:8786 (every "
                            "worker must see DATASET at the same path).")] = None,
    local: Annotated[int | None, typer.Option(
        "--local", help="Start a local Dask cluster of N single-threaded worker processes.")
    ] = None,
    chunk_frames: Annotated[int, typer.Option(
        "--chunk-frames", help="Frames per pcd task (long sequences are split).")] = 500,
    threads: Annotated[int, typer.Option(
        "--threads", help="Torch threads per SAA task (bit-identical results need the same "
                          "value).")] = 1,
    retries: Annotated[int, typer.Option(
        "--retries", help="Extra attempts of a failing task before it is reported.")] = 2,
    window: Annotated[str, typer.Option(
        "--window", help="accumulate: frames kept, 'all', a count (30) or seconds (2.5s).")
    ] = "all",
    max_points: Annotated[int, typer.Option(
        "--max-points", help="accumulate: cap on accumulated points (0: no cap).")] = 20000,
    voxel: Annotated[float | None, typer.Option(
        "--voxel", help="accumulate: voxel edge in metres of each written cloud.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="accumulate: seed of the cap.")] = 0,
    name: Annotated[str, typer.Option(
        "--name", help="accumulate/label: folder azi_pcd_<name>_accumulated.")] = "dreampcd",
    options: Annotated[Path | None, typer.Option(
        "--options", help="pcd/accumulate: YAML file of single-frame point-cloud options.")
    ] = None,
    clamp_poses: Annotated[bool, typer.Option(
        "--clamp-poses", help="accumulate: hold the first/last pose outside the trajectory.")
    ] = False,
    saa_voxel: Annotated[float, typer.Option(
        "--saa-voxel", help="saa: voxel edge in metres.")] = 0.02,
    saa_max_range: Annotated[float, typer.Option(
        "--saa-max-range", help="saa: FoV maximum range in metres.")] = 5.0,
    saa_device: Annotated[str, typer.Option(
        "--saa-device", help="saa: torch device, cpu or cuda.")] = "cpu",
    label_radius: Annotated[float | None, typer.Option(
        "--label-radius", help="label: LiDAR neighbourhood radius in metres (default two "
                               "range bins).")] = None,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Recompute finished outputs instead of skipping them.")] = False,
    timeout: Annotated[float | None, typer.Option(
        "--timeout", help="Give up after this many seconds (finished work is kept).")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Run pipeline steps over a whole dataset, in process or on a Dask cluster.

    Idempotent and resumable: finished tasks (done-markers in <sequence>/.dreampcd-process/)
    are skipped; failures are retried, then reported per sequence while the others go on
    (exit code 1 when any task failed).
    """
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.cluster import ProcessSettings, process_dataset
        from dreampcd.dsp.command import load_options
        from dreampcd.nca.sequence import parse_window

        if scheduler is not None and local is not None:
            raise typer.BadParameter("give --scheduler or --local, not both")
        window_frames, window_s = parse_window(window)
        saa_options = None
        if "saa" in steps:
            from dreampcd.saa import FieldOfView
            from dreampcd.saa.sequence import SAAOptions

            saa_options = SAAOptions(voxel_size=saa_voxel,
                                     fov=FieldOfView(50.0, 20.0, 0.1, saa_max_range))
        settings = ProcessSettings(
            steps=tuple(s.strip() for s in steps.split(",") if s.strip()),
            pcd_options=load_options(options).model_dump(mode="json"),
            chunk_frames=chunk_frames, window_frames=window_frames, window_s=window_s,
            max_points=max_points or None, voxel_size=voxel, seed=seed, name=name,
            clamp_poses=clamp_poses, label_radius=label_radius, saa_options=saa_options,
            saa_device=saa_device, threads=threads, overwrite=overwrite, retries=retries)
        report = process_dataset(dataset, settings, scheduler=scheduler, n_workers=local,
                                 progress=not quiet, timeout_s=timeout)
    except DreamPCDError as exc:
        _fail(exc)
    table = Table(title=f"dreampcd process {dataset}")
    for column in ("sequence", "done", "skipped", "failed", "problem"):
        table.add_column(column)
    for seq_name, outcomes in report.by_sequence().items():
        bad = [o for o in outcomes if o.status in ("failed", "blocked")]
        table.add_row(seq_name, str(sum(o.status == "done" for o in outcomes)),
                      str(sum(o.status == "skipped" for o in outcomes)), str(len(bad)),
                      "; ".join(f"{o.task.task_id}: {o.error}" for o in bad))
    console.print(table)
    console.print(f"{len(report.outcomes)} tasks: {report.count('done')} done, "
                  f"{report.count('skipped')} already done, {len(report.failed)} failed "
                  f"({report.seconds:.1f} s)")
    if not report.ok:
        raise typer.Exit(code=1)


@app.command()
def simulate(
    out: Annotated[Path, typer.Option("--out", help="Output sequence folder (RadarEyes layout).")],
    scene: Annotated[str, typer.Option(
        "--scene", help="Scene: room, corridor, hall, lab, parking, or a scene YAML file "
                        "(e.g. the scene.yaml of an earlier simulation).")] = "room",
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random choice; the same "
                                                     "seed gives byte-identical files.")] = 0,
    seconds: Annotated[float, typer.Option("--seconds", help="Duration in seconds.")] = 10.0,
    radars: Annotated[str, typer.Option(
        "--radars", help="Comma-separated radars to simulate: horizontal, vertical (or "
                         "'none').")] = "horizontal,vertical",
    lidar: Annotated[bool, typer.Option("--lidar/--no-lidar", help="Simulate the LiDAR.")
                     ] = True,
    multipath: Annotated[bool, typer.Option(
        "--multipath/--no-multipath", help="First-order multipath through walls and floor "
                                           "(image method).")] = True,
    snr_db: Annotated[float, typer.Option(
        "--snr-db", help="SNR per ADC sample of a 1 m^2 target at 5 m on boresight, dB "
                         "(sets the thermal noise).")] = 15.0,
    no_noise: Annotated[bool, typer.Option("--no-noise", help="No thermal noise.")] = False,
    coupling_db: Annotated[float, typer.Option(
        "--coupling-db", help="Near-range antenna coupling level, dB above that 1 m^2 "
                              "target.")] = 30.0,
    no_coupling: Annotated[bool, typer.Option("--no-coupling", help="No antenna coupling.")
                           ] = False,
    quantize: Annotated[bool, typer.Option(
        "--quantize", help="Quantise the ADC samples to int16 (stored as counts).")] = False,
    odometry_noise: Annotated[float, typer.Option(
        "--odometry-noise", help="Scale of the odometry error model for Camera_ZED/pose.txt "
                                 "(0 = true poses; 1 = 1 % distance error, 0.5 deg/sqrt(m) "
                                 "heading drift, 2 mm jitter).")] = 0.0,
    dropped_frames: Annotated[int, typer.Option(
        "--dropped-frames", help="Frames of each radar to drop (listed in del_frame.txt).")
    ] = 0,
    spacing: Annotated[float, typer.Option(
        "--spacing", help="Spacing of the radar scatterers on surfaces, metres.")] = 0.1,
    workers: Annotated[int, typer.Option(
        "--workers", help="Parallel worker processes (the files do not depend on it).")] = 2,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Replace a folder simulated with other settings (otherwise "
                            "same settings resume).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Simulate the RadarEyes rig (two AWR1843 radars, 128-beam LiDAR, odometry) driving through
    a scene, and write the sequence with its ground truth (scene.yaml, groundtruth/)."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.sim import simulate_sequence

        chosen = tuple(r.strip() for r in radars.split(",") if r.strip() and r.strip() != "none")
        folder = simulate_sequence(
            out, scene, seed=seed, seconds=seconds, progress=not quiet, overwrite=overwrite,
            workers=workers, radars=chosen, lidar=lidar, multipath=multipath,
            snr_db=None if no_noise else snr_db,
            coupling_db=None if no_coupling else coupling_db, quantize_int16=quantize,
            odometry_noise=odometry_noise, dropped_frames=dropped_frames,
            scatterer_spacing_m=spacing)
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{folder}: simulated {seconds:g} s of scene {scene!r} (seed {seed}), radars "
                  f"{', '.join(chosen) or 'none'}, LiDAR {'on' if lidar else 'off'}")


@app.command()
def reconstruct(
    sequence: Annotated[Path, typer.Argument(help="RadarEyes-layout sequence folder.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (per-frame and final "
                                                    "clouds, timings, resume state).")],
    without: Annotated[list[str] | None, typer.Option(
        "--without", help="Switch a stage off (ablation): nca, saa or rdm; repeatable.")] = None,
    weights: Annotated[Path | None, typer.Option(
        "--weights", help="RDM checkpoint (default: the shipped weights; see below for a "
                          "simulated sequence).")] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="Pipeline settings YAML (keys of dreampcd.pipeline.PipelineConfig)."
    )] = None,
    device: Annotated[str | None, typer.Option(
        "--device", help="Torch device for SAA and RDM: cpu or cuda.")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help=THREADS_HELP)] = None,
    overwrite: Annotated[bool, typer.Option(
        "--overwrite", help="Start again instead of resuming a folder made with other "
                            "settings.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Run the causal DREAM-PCD pipeline (NCA + SAA + RDM + fusion) over a sequence and write
    the reconstruction of every frame; an interrupted run resumes. A simulated sequence without
    --weights and --config runs as the demo does: the shipped weights for simulated data with
    the settings they were trained with (the full benchmark's)."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.datasets import Sequence
        from dreampcd.evaluation.benchmark import simulated_pipeline
        from dreampcd.pipeline import PipelineConfig, reconstruct_sequence

        _set_threads(threads)
        if config is None and weights is None and Sequence(sequence).simulated:
            base = simulated_pipeline()
            console.print("a simulated sequence: the shipped weights for simulated data "
                          f"({base.weights.name}) with the full benchmark's settings")
        else:
            base = PipelineConfig.from_yaml(config) if config else PipelineConfig()
        update = {}
        if without:
            update["without"] = tuple(without)
        if weights is not None:
            update["weights"] = weights
        if device is not None:
            update["device"] = device
        settings = PipelineConfig.model_validate({**base.model_dump(), **update})
        summary = reconstruct_sequence(sequence, out, settings, overwrite=overwrite,
                                       progress=not quiet)
    except (DreamPCDError, ValueError) as exc:
        _fail(exc)
    console.print(f"{summary.out}: {summary.frames_total} frames "
                  f"({summary.frames_skipped} resumed), final cloud {summary.final_points} "
                  f"points in final.ply")


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("dreampcd-demo"),
    seconds: Annotated[float, typer.Option("--seconds", help="Simulated duration, s.")] = 5.0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the simulated scene.")] = 7,
    device: Annotated[str, typer.Option("--device", help="Torch device: cpu or cuda.")] = "cpu",
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bars.")] = False,
) -> None:
    """Simulate a short indoor sequence, reconstruct it with DREAM-PCD (shipped weights) and the
    traditional baseline, and write clouds, a metrics table and figures."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.demo import run_demo

        result = run_demo(out, seconds=seconds, seed=seed, device=device, progress=not quiet)
    except DreamPCDError as exc:
        _fail(exc)
    table = Table(title=f"DREAM-PCD demo ({result.out})")
    for col in result.rows[0]:
        table.add_column(col)
    for row in result.rows:
        table.add_row(*(f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values()))
    console.print(table)
    for label, paths in (("tables", [result.table_markdown, result.table_csv]),
                         ("figures", result.figures), ("clouds", result.clouds)):
        console.print(f"[bold]{label}:[/bold] " + ", ".join(str(p) for p in paths))


@app.command()
def benchmark(
    train: Annotated[list[Path] | None, typer.Option(
        "--train", help="Training sequence folder (repeat the option for several). Trains the "
                        "RPDNet-, MilliPCD- and RadarHD-style baselines.")] = None,
    test: Annotated[list[Path] | None, typer.Option(
        "--test", help="Test sequence folder (repeat for several); its table column comes "
                       "from scene.yaml and the radar config, or from --group.")] = None,
    out: Annotated[Path, typer.Option(
        "--out", help="Report folder (tables, figures, models, per-method results; a rerun "
                      "skips finished results).")] = Path("benchmark_report"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="Quick settings: 3 scored frames + the last, EMD on 1024 points, "
                        "shorter training, SAA within 3 m (8 m otherwise).")] = False,
    weights: Annotated[Path | None, typer.Option(
        "--weights", help="RDM checkpoint for DREAM-PCD (default: a network trained on the "
        "training sequences, like every learned baseline).")
    ] = None,
    group: Annotated[list[str] | None, typer.Option(
        "--group", help="SEQUENCE_NAME=GROUP: force the column group of a test sequence "
                        "(indoor, outdoor, new-radar, new-environment, coloradar).")] = None,
    methods: Annotated[str | None, typer.Option(
        "--methods", help="Comma-separated subset of methods (default all): traditional, "
                          "music, rpdnet, millipcd, radarhd, dreampcd, dreampcd-without-nca, "
                          "dreampcd-without-saa, dreampcd-without-rdm.")] = None,
    simulate: Annotated[Path | None, typer.Option(
        "--simulate", help="Simulate the benchmark's train/test sets (fixed seeds; --quick: "
                           "the small set) into this folder and use them when --train/--test "
                           "are not given.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of training and subsampling.")] = 0,
    reuse: Annotated[Path | None, typer.Option(
        "--reuse", help="Another report folder: copy its trained models and results that were "
                        "made with the same settings as far as they depend on them (same "
                        "sequences and code assumed), and run only the rest.")] = None,
    threads: Annotated[int | None, typer.Option("--threads", help=THREADS_HELP)] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bars.")] = False,
) -> None:
    """Evaluate every method and ablation against the LiDAR map: Tables I and II (Markdown +
    CSV), the BEV table and error-CDF / BEV figures (PNG)."""
    from dreampcd.errors import DreamPCDError

    try:
        from dreampcd.evaluation.command import benchmark_command

        _set_threads(threads)
        report = benchmark_command(train or [], test or [], out, quick=quick, weights=weights,
                                   groups=group or [], methods=methods, simulate=simulate,
                                   seed=seed, progress=not quiet, log=console.print,
                                   reuse=reuse)
    except DreamPCDError as exc:
        _fail(exc)
    console.print(f"{report.out}: {len(report.results)} results ({report.skipped} reused), "
                  f"tables and figures in {report.out / 'report.md'}")
    for method, sequence, why in report.failures:
        console.print(f"  not run: {method} on {sequence}: {why}")


if __name__ == "__main__":  # pragma: no cover
    app()
