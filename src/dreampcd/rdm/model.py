"""The RDM network: a DGCNN-style point segmentation model with one clean-logit per point.

Layout (Wang et al., "Dynamic Graph CNN", 2019, adapted as in DREAM-PCD):

1. **Spatial transform**: an EdgeConv over the spatial k-NN graph, a point-wise layer, max
   pooling and a small MLP predict a 3x3 matrix (initialised to the identity) that multiplies the
   xyz columns of the input.
2. **EdgeConv blocks** (``edge_channels``, three by default): the first uses the spatial k-NN
   graph of the points, every later block recomputes the k nearest neighbours in the feature space
   of its own input (the dynamic graph). An edge layer maps ``[f_j - f_i, f_i]`` through a linear
   layer, batch norm and LeakyReLU(0.2) and takes the maximum over the k neighbours, followed by a
   point-wise layer.
3. **Global feature**: a point-wise layer on the concatenated block outputs, max-pooled over the
   cloud.
With ``translation_invariant`` (the default) the x and y columns are left out of the centre
term of the first EdgeConv layer and of the spatial transform's, and the transform's 3x3
matrix acts on x, y only as offsets (the height z is passed on untransformed), so horizontal
position enters only as offsets to neighbours: the output does not change when the cloud is
moved in x, y (z, the height, stays absolute).

4. **Head**: per point, ``[global, block outputs]`` through two layers with dropout and a final
   linear layer giving one logit (clean = 1).

The edge layer uses the identity ``W [f_j - f_i, f_i] = W_a f_j + (W_b - W_a) f_i``: both terms
are computed once per point and the neighbour term is gathered, which is exactly the DGCNN edge
convolution at a fraction of the cost. Likewise the head's global term is computed once per cloud.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from dreampcd.rdm.knn import gather_neighbours, knn_indices


@dataclass
class RDMConfig:
    """Architecture of :class:`RDMNet` (stored in checkpoints)."""

    in_features: int = 9
    k: int = 20
    edge_channels: tuple[int, ...] = (64, 64, 64)
    global_channels: int = 256
    head_channels: tuple[int, ...] = (128, 64)
    dropout: float = 0.5
    spatial_transform: bool = True
    knn_chunk: int = 1024
    translation_invariant: bool = True
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["edge_channels"] = list(self.edge_channels)
        d["head_channels"] = list(self.head_channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> RDMConfig:
        d = dict(d)
        d.setdefault("translation_invariant", False)  # checkpoints written before the option
        d["edge_channels"] = tuple(d["edge_channels"])
        d["head_channels"] = tuple(d["head_channels"])
        return cls(**d)


class EdgeConv(nn.Module):
    """One EdgeConv layer: max over neighbours j of LeakyReLU(BN(W [f_j - f_i, f_i])).

    ``forward(features (B, N, C), indices (B, N, k)) -> (B, N, out_channels)``.
    ``centre_mask`` (C,) of 0/1 removes columns from the centre term ``f_i`` (they then enter
    only through the neighbour offsets ``f_j - f_i``).
    """

    def __init__(self, in_channels: int, out_channels: int,
                 centre_mask: torch.Tensor | None = None) -> None:
        super().__init__()
        mask = torch.ones(in_channels) if centre_mask is None else centre_mask.float()
        self.register_buffer("centre_mask", mask, persistent=False)
        self.neighbour = nn.Linear(in_channels, out_channels, bias=False)  # W_a
        self.centre = nn.Linear(in_channels, out_channels, bias=False)  # W_b
        self.norm = nn.BatchNorm1d(out_channels)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, features: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
        a = self.neighbour(features)  # W_a f
        c = self.centre(features * self.centre_mask) - a  # W_b (m * f) - W_a f
        norm = self.norm
        if not self.training and norm.running_var is not None:
            # Inference: batch norm is then a per-channel affine map s x + t and LeakyReLU is
            # increasing, so the maximum over neighbours of act(s (a_j + c) + t) is
            # act(s (ext_j a_j + c) + t) with ext = max where s >= 0 and min where s < 0:
            # the (B, N, k, C) edge tensor needs only the gather and the maximum.
            scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
            shift = norm.bias - norm.running_mean * scale
            sign = torch.where(scale >= 0, 1.0, -1.0).to(a.dtype)
            extreme = gather_neighbours(a * sign, indices).amax(dim=2)  # max of sign * a_j
            return self.act(scale.abs() * extreme + scale * c + shift)
        edges = gather_neighbours(a, indices) + c.unsqueeze(2)  # (B, N, k, C_out)
        shape = edges.shape
        edges = self.act(self.norm(edges.reshape(-1, shape[-1])).reshape(shape))
        return edges.amax(dim=2)


class PointLayer(nn.Module):
    """Point-wise linear + batch norm + LeakyReLU(0.2) on (B, N, C)."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.linear = nn.Linear(in_channels, out_channels, bias=False)
        self.norm = nn.BatchNorm1d(out_channels)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.linear(x)
        shape = y.shape
        return self.act(self.norm(y.reshape(-1, shape[-1])).reshape(shape))


class SpatialTransform(nn.Module):
    """Predicts a (B, 3, 3) matrix from the xyz columns and the spatial graph (identity at init)."""

    def __init__(self, centre_mask: torch.Tensor | None = None) -> None:
        super().__init__()
        self.edge = EdgeConv(3, 64, centre_mask)
        self.point = PointLayer(64, 128)
        self.mlp = nn.Sequential(nn.Linear(128, 64), nn.LeakyReLU(0.2), nn.Linear(64, 9))
        nn.init.zeros_(self.mlp[-1].weight)
        with torch.no_grad():
            self.mlp[-1].bias.copy_(torch.eye(3).reshape(-1))

    def forward(self, xyz: torch.Tensor, indices: torch.Tensor) -> torch.Tensor:
        g = self.point(self.edge(xyz, indices)).amax(dim=1)
        return self.mlp(g).reshape(-1, 3, 3)


class RDMNet(nn.Module):
    """DGCNN-style clean/noise segmentation network.

    ``forward(features)``: ``features`` float32 (B, N, in_features), normalised, the first three
    columns the (centred, scaled) xyz; returns float32 logits (B, N), clean = positive.
    """

    def __init__(self, config: RDMConfig) -> None:
        super().__init__()
        self.config = config
        xy_free = torch.ones(config.in_features)
        if config.translation_invariant:
            xy_free[:2] = 0  # x, y enter only as neighbour offsets
        self.transform = SpatialTransform(xy_free[:3]) if config.spatial_transform else None
        self.edges = nn.ModuleList()
        self.points = nn.ModuleList()
        c_in = config.in_features
        for i, c in enumerate(config.edge_channels):
            self.edges.append(EdgeConv(c_in, c, xy_free if i == 0 else None))
            self.points.append(PointLayer(c, c))
            c_in = c
        local = sum(config.edge_channels)
        self.global_layer = PointLayer(local, config.global_channels)
        h0 = config.head_channels[0]
        self.head_local = nn.Linear(local, h0, bias=False)
        self.head_global = nn.Linear(config.global_channels, h0, bias=False)
        self.head_norm = nn.BatchNorm1d(h0)
        layers: list[nn.Module] = [nn.LeakyReLU(0.2), nn.Dropout(config.dropout)]
        prev = h0
        for h in config.head_channels[1:]:
            layers += [nn.Linear(prev, h), nn.LeakyReLU(0.2), nn.Dropout(config.dropout)]
            prev = h
        layers.append(nn.Linear(prev, 1))
        self.head = nn.Sequential(*layers)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        if features.dim() != 3 or features.shape[-1] != cfg.in_features:
            from dreampcd.errors import FormatError

            raise FormatError(
                f"RDMNet expects features of shape (B, N, {cfg.in_features}), "
                f"got {tuple(features.shape)}"
            )
        xyz = features[..., :3]
        spatial = knn_indices(xyz.detach(), cfg.k, cfg.knn_chunk)
        x = features
        if self.transform is not None:
            matrix = self.transform(xyz, spatial)
            moved = torch.bmm(xyz, matrix)
            if cfg.translation_invariant:  # keep the height itself; x, y mix only as offsets
                moved = torch.cat([moved[..., :2], xyz[..., 2:]], dim=-1)
            x = torch.cat([moved, features[..., 3:]], dim=-1)
        outputs = []
        for i, (edge, point) in enumerate(zip(self.edges, self.points, strict=True)):
            graph = spatial if i == 0 else knn_indices(x.detach(), cfg.k, cfg.knn_chunk)
            x = point(edge(x, graph))
            outputs.append(x)
        local = torch.cat(outputs, dim=-1)
        global_feature = self.global_layer(local).amax(dim=1)  # (B, G)
        h = self.head_local(local) + self.head_global(global_feature).unsqueeze(1)
        shape = h.shape
        h = self.head_norm(h.reshape(-1, shape[-1])).reshape(shape)
        return self.head(h).squeeze(-1)
