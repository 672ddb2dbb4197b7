import csv

from reflector_scene import SCENE

WALL = ("  - {type: rectangle, center: [-3.6, 0.0, 1.0], axis_u: [0, 1, 0], axis_v: [0, 0, 1], "
        "size: [4, 2], material: concrete}\n")


def test_demo_writes_its_table_figures_and_clouds(tmp_path):
    from dreampcd.demo import run_demo

    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE + WALL)
    result = run_demo(tmp_path / "demo", seconds=0.5, seed=1, scene=str(scene), progress=False)
    with open(result.table_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["method"] for r in rows] == ["Traditional (last frame)",
                                           "Traditional (all frames)", "DREAM-PCD"]
    # the accumulated baseline holds every frame's points, the last frame only its own
    assert int(rows[1]["points"]) > int(rows[0]["points"]) > 0
    assert result.table_markdown.read_text().count("\n| ") == 4  # header + 3 rows
    for path in [*result.figures, *result.clouds]:
        assert path.is_file() and path.stat().st_size > 300, path


def test_shipped_simulated_weights_are_the_benchmark_network():
    """The demo runs the benchmark's settings, so the shipped network must take the benchmark's
    inputs: SAA points classified, the Doppler residual feature."""
    from dreampcd.evaluation.training import benchmark_rdm_features
    from dreampcd.rdm.checkpoint import read_checkpoint
    from dreampcd.rdm.inference import simulated_weights_path

    data = read_checkpoint(simulated_weights_path())
    assert data["feature_config"] == benchmark_rdm_features().to_dict()
    assert 0 < data["threshold"] < 1


def test_documented_reconstruct_yaml_is_the_demo_settings(tmp_path):
    """docs/pipeline.md's `--config` YAML for simulated sequences is `simulated_pipeline()`
    without its weights (which a YAML cannot name: they live in the installed package)."""
    import re
    from pathlib import Path

    from dreampcd.evaluation.benchmark import simulated_pipeline
    from dreampcd.pipeline import PipelineConfig

    doc = (Path(__file__).parents[2] / "docs" / "pipeline.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", doc, re.S)
    assert block, "docs/pipeline.md: no yaml block"
    path = tmp_path / "simulated.yaml"
    path.write_text(block.group(1))
    expected = simulated_pipeline().model_copy(update={"weights": None})
    assert PipelineConfig.from_yaml(path) == expected
