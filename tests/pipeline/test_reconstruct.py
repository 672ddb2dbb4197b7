"""`dreampcd reconstruct` / `reconstruct_sequence`: the files, resuming after an interruption,
refusing a folder made with other settings."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from dreampcd.cli import app
from dreampcd.errors import ConfigError
from dreampcd.pipeline import DreamPCD, PipelineConfig, reconstruct_sequence
from dreampcd.pointcloud import PointCloud

SETTINGS = "saa_voxel_m: 0.25\nsaa_bounds: [-3.5, -1.5, -1.0, 1.0, 0.0, 1.2]\n"


def test_command_writes_every_frame_and_resumes(reflector_sequence, tmp_path):
    seq = reflector_sequence
    (tmp_path / "pipeline.yaml").write_text(SETTINGS)
    out = tmp_path / "out"
    args = ["reconstruct", str(seq.path), "--out", str(out), "--without", "rdm", "--config",
            str(tmp_path / "pipeline.yaml"), "--threads", "1", "--quiet"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    numbers = seq.frame_numbers("1843_azi").tolist()
    assert sorted(int(p.stem.split("_")[1]) for p in (out / "frames").glob("*.ply")) == numbers
    config = PipelineConfig.model_validate({**PipelineConfig.from_yaml(tmp_path / "pipeline.yaml")
                                            .model_dump(), "without": ("rdm",)})
    last = list(DreamPCD(config).run(seq))[-1]
    final = PointCloud.load_ply(out / "final.ply")
    np.testing.assert_allclose(final.xyz, last.output.xyz)
    nca = PointCloud.load_ply(out / "final_nca.ply")
    assert {"origin_x", "probability", "frame"} <= set(nca.attributes)
    assert len(PointCloud.load_ply(out / "final_saa.ply")) == len(last.saa)
    assert len((out / "timings.csv").read_text().splitlines()) == len(numbers) + 1
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and f"({len(numbers)} resumed)" in " ".join(again.output.split())
    # a settings file written before an option existed (its default then) still resumes
    recorded = json.loads((out / "pipeline.json").read_text())
    del recorded["config"]["line_of_sight"]
    (out / "pipeline.json").write_text(json.dumps(recorded))
    assert CliRunner().invoke(app, args).exit_code == 0
    # other settings in the same folder are refused; --threads must be positive
    other = CliRunner().invoke(app, args[:4] + ["--quiet"])
    assert other.exit_code != 0 and "other settings" in other.output
    bad = CliRunner().invoke(app, args[:-3] + ["--threads", "0"])
    assert bad.exit_code != 0 and "--threads must be >= 1" in bad.output


def test_an_interrupted_run_continues_to_the_same_clouds(reflector_sequence, tmp_path,
                                                         monkeypatch):
    seq = reflector_sequence
    (tmp_path / "p.yaml").write_text(SETTINGS)
    config = PipelineConfig.model_validate(
        {**PipelineConfig.from_yaml(tmp_path / "p.yaml").model_dump(), "without": ("rdm",)})
    whole = reconstruct_sequence(seq, tmp_path / "whole", config, progress=False)
    save = PointCloud.save_ply
    written = []

    def crash_at_the_fourth_frame(self, path):
        if "frame_" in str(path) and len(written) == 3:
            raise KeyboardInterrupt
        written.append(path)
        save(self, path)

    monkeypatch.setattr(PointCloud, "save_ply", crash_at_the_fourth_frame)
    with pytest.raises(KeyboardInterrupt):
        reconstruct_sequence(seq, tmp_path / "cut", config, checkpoint_every=2, progress=False)
    monkeypatch.setattr(PointCloud, "save_ply", save)
    resumed = reconstruct_sequence(seq, tmp_path / "cut", config, progress=False)
    assert resumed.frames_skipped == 2 and resumed.final_points == whole.final_points
    for name in ["final.ply", *(f"frames/{p.name}" for p in (tmp_path / "whole/frames").iterdir())]:
        a, b = (PointCloud.load_ply(tmp_path / d / name) for d in ("whole", "cut"))
        np.testing.assert_array_equal(a.xyz, b.xyz)
    with pytest.raises(ConfigError, match="other settings"):
        reconstruct_sequence(seq, tmp_path / "cut", config.model_copy(update={"without": ()}),
                             progress=False)


def test_a_simulated_sequence_runs_with_the_simulated_weights_and_their_settings(
        reflector_sequence, tmp_path):
    """Without --weights and --config a simulated sequence gets the network trained on simulated
    data and the settings it was trained with (`simulated_pipeline`), not the real-data ones."""
    from dreampcd.datasets import Sequence
    from dreampcd.evaluation.benchmark import BENCHMARK_RDM_THRESHOLD, simulated_pipeline
    from dreampcd.rdm.inference import simulated_weights_path

    assert reflector_sequence.simulated and not Sequence(tmp_path).simulated
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["reconstruct", str(reflector_sequence.path), "--out",
                                      str(out), "--without", "saa", "--threads", "1", "--quiet"])
    assert result.exit_code == 0, result.output
    assert "shipped weights for simulated data" in " ".join(result.output.split())
    recorded = PipelineConfig.model_validate(json.loads((out / "pipeline.json").read_text())
                                             ["config"])
    assert recorded.weights == simulated_weights_path()
    assert recorded.rdm_threshold == BENCHMARK_RDM_THRESHOLD
    assert recorded == simulated_pipeline().model_copy(update={"without": ("saa",)})
