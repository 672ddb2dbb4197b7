import numpy as np
import pytest
import torch

from dreampcd.pointcloud import PointCloud
from dreampcd.rdm.checkpoint import CheckpointError, read_checkpoint
from dreampcd.rdm.data import Augmentation, LabelledCloud, draw_sample, partition
from dreampcd.rdm.features import FeatureConfig
from dreampcd.rdm.inference import Denoiser
from dreampcd.rdm.metrics import binary_metrics
from dreampcd.rdm.model import RDMConfig
from dreampcd.rdm.train import TrainConfig, resume_path, train

TINY = RDMConfig(k=8, edge_channels=(16, 16), global_channels=32, head_channels=(32,),
                 dropout=0.0)


def tiny_config(**kw):
    base = dict(n_points=256, batch_size=2, epochs=2, steps_per_epoch=5, lr=5e-3, seed=3,
                restart_epochs=100)
    base.update(kw)
    return TrainConfig(**base)


def test_tiny_model_overfits_small_labelled_set(tmp_path, scene):
    nca, saa = scene(120, 120, seed=0)
    cloud = LabelledCloud(nca, saa, "scene/frame_1")
    cfg = tiny_config(epochs=12, steps_per_epoch=10, loss="bce", patience=100,
                      augmentation=Augmentation(rotation_deg=0, scale=0, jitter_m=0))
    metrics = train([cloud], [cloud], tmp_path / "m.pt", cfg, TINY, progress=False)
    d = Denoiser.load(tmp_path / "m.pt", device="cpu")
    p = d.predict(nca, saa)
    assert p.shape == (240,) and p.dtype == np.float32
    f1 = binary_metrics(p >= 0.5, nca["label"] > 0.5)["f1"]
    assert f1 > 0.9, (f1, metrics["best"])


def _weights(path):
    return read_checkpoint(path)["state_dict"]


def test_same_seed_same_weights_and_resume(tmp_path, scene):
    nca, saa = scene(60, 60, seed=1)
    cloud = LabelledCloud(nca, saa, "s/frame_1")
    cfg = tiny_config(epochs=2)
    train([cloud], [cloud], tmp_path / "a.pt", cfg, TINY, progress=False)
    train([cloud], [cloud], tmp_path / "b.pt", cfg, TINY, progress=False)
    wa, wb = _weights(tmp_path / "a.pt"), _weights(tmp_path / "b.pt")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    # a different seed gives different weights
    train([cloud], [cloud], tmp_path / "c.pt", tiny_config(epochs=2, seed=4), TINY,
          progress=False)
    assert not all(torch.equal(wa[k], v) for k, v in _weights(tmp_path / "c.pt").items())
    # interrupted after one epoch, resumed: the same last state as the uninterrupted run
    train([cloud], [cloud], tmp_path / "r.pt", tiny_config(epochs=1), TINY, progress=False)
    train([cloud], [cloud], tmp_path / "r.pt", cfg, TINY, resume=True, progress=False)
    la, lr = _weights(resume_path(tmp_path / "a.pt")), _weights(resume_path(tmp_path / "r.pt"))
    assert all(torch.equal(la[k], lr[k]) for k in la)


def test_checkpoint_round_trip_and_contents(tmp_path, scene):
    nca, saa = scene(40, 60, seed=2)
    cloud = LabelledCloud(nca, saa, "s/frame_1")
    train([cloud], [cloud], tmp_path / "m.pt", tiny_config(epochs=1), TINY, progress=False)
    data = read_checkpoint(tmp_path / "m.pt")
    from dreampcd import __version__

    assert data["dreampcd_version"] == __version__
    assert data["feature_config"] == FeatureConfig().to_dict()
    assert len(data["normalizer"]["mean"]) == 9
    assert data["metrics"]["history"][0]["epoch"] == 1
    assert "training_state" not in data
    a = Denoiser.load(tmp_path / "m.pt", device="cpu")
    b = Denoiser.load(tmp_path / "m.pt", device="cpu")
    np.testing.assert_array_equal(a.predict(nca, saa), b.predict(nca, saa))


def test_corrupt_and_mismatched_checkpoints_are_clear_errors(tmp_path, scene):
    nca, saa = scene(40, 40, seed=2)
    cloud = LabelledCloud(nca, saa, "s/frame_1")
    train([cloud], [], tmp_path / "m.pt", tiny_config(epochs=1), TINY, progress=False)
    raw = (tmp_path / "m.pt").read_bytes()
    (tmp_path / "cut.pt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(CheckpointError, match="cut.pt"):
        Denoiser.load(tmp_path / "cut.pt")
    with pytest.raises(CheckpointError, match="not found"):
        Denoiser.load(tmp_path / "missing.pt")
    data = torch.load(tmp_path / "m.pt", weights_only=True)
    data["model_config"]["edge_channels"] = [16, 16, 16]
    torch.save(data, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="do not match"):
        Denoiser.load(tmp_path / "mismatch.pt")
    data = torch.load(tmp_path / "m.pt", weights_only=True)
    data["feature_config"]["use_saa"] = False
    torch.save(data, tmp_path / "features.pt")
    with pytest.raises(CheckpointError, match="input features"):
        Denoiser.load(tmp_path / "features.pt")
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="not an RDM checkpoint"):
        Denoiser.load(tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="training_state|no such"):
        train([cloud], [], tmp_path / "fresh.pt", tiny_config(), TINY, resume=True,
              progress=False)


def test_partition_covers_every_point_once_and_large_clouds_are_scored(tmp_path, scene):
    rng = np.random.default_rng(0)
    tiles = partition(1001, 256, rng)
    assert len(tiles) == 4 and max(len(t) for t in tiles) <= 256
    np.testing.assert_array_equal(np.sort(np.concatenate(tiles)), np.arange(1001))
    nca, saa = scene(400, 500, seed=5)  # 900 points, tiles of 256
    cloud = LabelledCloud(nca, saa, "s/frame_1")
    train([cloud], [], tmp_path / "m.pt", tiny_config(epochs=1), TINY, progress=False)
    d = Denoiser.load(tmp_path / "m.pt", device="cpu")
    p = d.predict(nca, saa)
    assert p.shape == (900,) and np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1))
    assert d.predict(nca.select(np.zeros(900, bool)), saa).shape == (0,)


def test_draw_sample_and_augmentation():
    rng = np.random.default_rng(0)
    f = rng.normal(size=(10, 6)).astype(np.float32)
    lab = np.arange(10, dtype=np.float32)
    x, y, v = draw_sample(f, lab, 16, rng)
    assert x.shape == (16, 6) and v.sum() == 10
    assert sorted(y[v].tolist()) == lab.tolist()  # every real point once, repeats invalid
    aug = Augmentation(rotation_deg=180, scale=0.0, jitter_m=0.0)
    g = aug(f, rng)
    # a rotation about z through the xy mean keeps pairwise distances, z and the other features
    d0 = np.linalg.norm(f[:, None, :3] - f[None, :, :3], axis=-1)
    d1 = np.linalg.norm(g[:, None, :3] - g[None, :, :3], axis=-1)
    np.testing.assert_allclose(d0, d1, atol=1e-5)
    np.testing.assert_array_equal(g[:, 2:], f[:, 2:])


def test_batched_tiles_equal_one_tile_at_a_time(tmp_path, scene):
    from dreampcd.rdm.inference import predict_tiles

    nca, saa = scene(300, 400, seed=6)  # 700 points -> 3 tiles of 233/234 points
    cloud = LabelledCloud(nca, saa, "s/frame_1")
    train([cloud], [], tmp_path / "m.pt", tiny_config(epochs=1), TINY, progress=False)
    d = Denoiser.load(tmp_path / "m.pt", device="cpu")
    f = cloud.features(d.feature_config)
    one = predict_tiles(d.model, d.normalizer, f, 256, seed=3, batch_tiles=1)
    batched = predict_tiles(d.model, d.normalizer, f, 256, seed=3, batch_tiles=16)
    np.testing.assert_allclose(one, batched, rtol=1e-5, atol=1e-6)


def test_shrink_draws_small_clouds_without_repeated_points():
    from dreampcd.rdm.features import Normalizer
    from dreampcd.rdm.train import _batch

    rng = np.random.default_rng(0)
    feats = [rng.normal(size=(n, 6)).astype(np.float32) for n in (40, 70, 500)]
    labels = [np.ones(len(f), np.float32) for f in feats]
    norm = Normalizer(np.zeros(6, np.float32), np.ones(6, np.float32))
    shrink = tiny_config(batch_size=3, small_clouds="shrink")
    for _ in range(5):
        x, _, valid = _batch(feats, labels, shrink, norm, rng, augment=False)
        assert x.shape[1] <= 256 and bool(valid.all())
        for sample in x.numpy():  # every point of a sample is a distinct point of its cloud
            assert len(np.unique(sample, axis=0)) == len(sample)
    x, _, valid = _batch(feats[:1], labels[:1], tiny_config(batch_size=2), norm, rng, False)
    assert x.shape[1] == 256 and int(valid.sum()) == 2 * 40  # "repeat" pads to n_points
    with pytest.raises(ValueError, match="small_clouds"):
        tiny_config(small_clouds="pad")


def test_joint_model_learns_to_classify_saa_points(tmp_path, scene):
    """With classify_saa the targets are the NCA labels then the SAA labels, and the trained
    model scores both: here half of the SAA points are moved off the walls (label 0)."""
    nca, saa = scene(120, 120, seed=2)
    rng = np.random.default_rng(2)
    bad = np.arange(len(saa)) % 2 == 1
    xyz = saa.xyz.copy()
    xyz[bad] = np.column_stack([rng.uniform(-2.5, 2.5, bad.sum()),
                                rng.uniform(3.2, 8.6, bad.sum()) * 0.9 - 0.2,
                                rng.uniform(-0.5, 1.0, bad.sum())])
    saa = PointCloud(xyz, {"intensity": saa["intensity"], "label": (~bad).astype(np.float32)},
                     "world")
    cloud = LabelledCloud(nca, saa, "scene/frame_1")
    joint = FeatureConfig(use_saa=True, classify_saa=True)
    np.testing.assert_array_equal(cloud.targets(joint), np.r_[nca["label"], saa["label"]])
    np.testing.assert_array_equal(cloud.targets(FeatureConfig()), nca["label"])
    cfg = tiny_config(epochs=15, steps_per_epoch=10, loss="bce", patience=100,
                      augmentation=Augmentation(rotation_deg=0, scale=0, jitter_m=0))
    train([cloud], [cloud], tmp_path / "j.pt", cfg, TINY, feature_config=joint, progress=False)
    d = Denoiser.load(tmp_path / "j.pt", device="cpu")
    assert d.classifies_saa
    p_nca, p_saa = d.predict_points(nca, saa)
    assert p_nca.shape == (len(nca),) and p_saa.shape == (len(saa),)
    np.testing.assert_array_equal(d.predict(nca, saa), p_nca)
    assert binary_metrics(p_saa >= 0.5, ~bad)["f1"] > 0.85
    assert binary_metrics(p_nca >= 0.5, nca["label"] > 0.5)["f1"] > 0.85
    # a model without SAA-point classification gives no SAA probabilities
    train([cloud], [cloud], tmp_path / "n.pt", tiny_config(), TINY, progress=False)
    assert Denoiser.load(tmp_path / "n.pt", device="cpu").predict_points(nca, saa)[1] is None
