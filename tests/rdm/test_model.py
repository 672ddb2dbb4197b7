import pytest
import torch

from dreampcd.errors import FormatError
from dreampcd.rdm.knn import knn_indices
from dreampcd.rdm.model import EdgeConv, RDMConfig, RDMNet


def test_edgeconv_matches_concatenated_edge_features():
    """The decomposed layer equals W [f_j - f_i, f_i] (the DGCNN edge convolution); in eval
    mode it takes the neighbour maximum before batch norm, so scales of both signs matter."""
    torch.manual_seed(0)
    layer = EdgeConv(4, 6).eval()
    with torch.no_grad():
        layer.norm.running_mean.normal_()
        layer.norm.running_var.uniform_(0.5, 2.0)
        layer.norm.weight.copy_(torch.tensor([1.5, -0.7, 0.3, -2.0, 1.0, -0.1]))
        layer.norm.bias.normal_()
    f = torch.randn(2, 30, 4)
    idx = knn_indices(f, 5)
    got = layer(f, idx)
    w = torch.cat([layer.neighbour.weight, layer.centre.weight], dim=1)  # (6, 8)
    fj = f[torch.arange(2)[:, None, None], idx]  # (2, 30, 5, 4)
    fi = f.unsqueeze(2).expand_as(fj)
    edge = torch.cat([fj - fi, fi], dim=-1) @ w.T
    edge = layer.act(layer.norm(edge.reshape(-1, 6)).reshape(edge.shape))
    torch.testing.assert_close(got, edge.amax(2))


def test_edgeconv_is_permutation_equivariant():
    torch.manual_seed(1)
    layer = EdgeConv(5, 8).eval()
    f = torch.randn(1, 64, 5)
    perm = torch.randperm(64)
    out = layer(f, knn_indices(f, 10))
    out_perm = layer(f[:, perm], knn_indices(f[:, perm], 10))
    torch.testing.assert_close(out_perm, out[:, perm])


def test_network_is_permutation_equivariant_and_shapes():
    torch.manual_seed(2)
    cfg = RDMConfig(in_features=9, k=8, edge_channels=(16, 16, 16), global_channels=32,
                    head_channels=(32, 16))
    net = RDMNet(cfg).eval()
    x = torch.randn(2, 100, 9)
    perm = torch.randperm(100)
    with torch.no_grad():
        y = net(x)
        y_perm = net(x[:, perm])
    assert y.shape == (2, 100)
    torch.testing.assert_close(y_perm, y[:, perm], rtol=1e-4, atol=1e-5)


def test_spatial_transform_starts_at_identity():
    net = RDMNet(RDMConfig(in_features=6, k=4, edge_channels=(8,), global_channels=8,
                           head_channels=(8,))).eval()
    xyz = torch.randn(1, 20, 3)
    m = net.transform(xyz, knn_indices(xyz, 4))
    torch.testing.assert_close(m, torch.eye(3).unsqueeze(0))


def test_wrong_feature_count_is_a_clear_error():
    net = RDMNet(RDMConfig(in_features=9, k=4, edge_channels=(8,), global_channels=8,
                           head_channels=(8,)))
    with pytest.raises(FormatError, match=r"\(B, N, 9\)"):
        net(torch.randn(1, 10, 6))


def test_config_round_trip():
    cfg = RDMConfig(in_features=6, edge_channels=(8, 4), head_channels=(3,))
    assert RDMConfig.from_dict(cfg.to_dict()) == cfg


def test_network_is_translation_invariant_in_xy():
    torch.manual_seed(3)
    cfg = RDMConfig(in_features=9, k=8, edge_channels=(16, 16), global_channels=32,
                    head_channels=(16,))
    net = RDMNet(cfg).eval()
    with torch.no_grad():  # a transform far from the identity
        net.transform.mlp[-1].bias.copy_(torch.randn(9))
        x = torch.randn(1, 80, 9)
        shifted = x.clone()
        shifted[..., 0] += 7.5
        shifted[..., 1] -= 3.0
        torch.testing.assert_close(net(shifted), net(x), rtol=1e-4, atol=1e-4)
        lifted = x.clone()
        lifted[..., 2] += 1.0  # height is a real feature
        assert not torch.allclose(net(lifted), net(x), atol=1e-4)
