"""The back-projection chunk arithmetic as one pure tensor function, for `torch.compile`."""

from __future__ import annotations

import torch

# Inductor options of the compiled kernel. The interpolation's bin indices are clamped into the
# table before they are used (and `BackProjector.push` rejects non-finite positions, so no NaN
# reaches them), which makes inductor's per-element bounds assertion on the indirect loads
# redundant; without it the kernel runs about 1.6x faster on a CPU.
COMPILE_OPTIONS = {"assert_indirect_indexing": False}


def fused_contributions(u, usq, tx_q, tx_n, tx_n2, rx_q, rx_n, rx_n2, kappa0, angle0, slope,
                        mask, inv_bin: float, curvature: float, table, n_tx: int, n_rx: int):
    """The arithmetic of `BackProjector._contributions` followed by the FoV mask and the sum
    over positions, as one pure function (what ``BackProjector(compile=True)`` hands to
    `torch.compile`): returns float32 (V,) real and imaginary parts of the chunk's
    contribution to every voxel. table: float32 (P*T*R, B, 4) packed re, im, next re - re,
    next im - im; mask: float32 (P, V); the other arguments are the `_line_constants` rows
    and the tile's voxels."""
    n_lines, n_bins = table.shape[0], table.shape[1]
    n_pos = n_lines // (n_tx * n_rx)
    nt = usq[None] - 2.0 * _dot(tx_q, u)
    dt = nt / (torch.sqrt(torch.clamp(nt + tx_n2, min=0.0)) + tx_n)
    nr = usq[None] - 2.0 * _dot(rx_q, u)
    dr = nr / (torch.sqrt(torch.clamp(nr + rx_n2, min=0.0)) + rx_n)
    delta = (dr.view(n_pos, n_tx, n_rx, -1) + dt.view(n_pos, n_tx, 1, -1)).view(n_lines, -1)
    kappa = torch.clamp(kappa0 + delta * inv_bin, 0.0, n_bins - 1.0 - 1e-3)
    base = kappa.to(torch.int64)
    weight = kappa - base.to(torch.float32)
    rows = torch.arange(n_lines, device=table.device)[:, None]
    entry = table[rows, base]  # (n_lines, V, 4): re, im, d re, d im at the lower bin
    re = entry[..., 0] + weight * entry[..., 2]
    im = entry[..., 1] + weight * entry[..., 3]
    angle = angle0 + slope * delta + curvature * delta * delta
    cos, sin = torch.cos(angle), torch.sin(angle)
    weight_pos = mask.view(n_pos, 1, -1)
    out_re = ((re * cos - im * sin).view(n_pos, n_tx * n_rx, -1) * weight_pos).sum(dim=(0, 1))
    out_im = ((re * sin + im * cos).view(n_pos, n_tx * n_rx, -1) * weight_pos).sum(dim=(0, 1))
    return out_re, out_im


def _dot(q, u):
    """(A, V) dot products of q (A, 3) and u (V, 3), written pointwise so that inductor fuses
    them into the kernel's loop (a K = 3 matrix product gains nothing from a GEMM call)."""
    return (q[:, 0:1] * u[:, 0] + q[:, 1:2] * u[:, 1]) + q[:, 2:3] * u[:, 2]


def fov_mask(u, q_sensor, rot, limits, use_angles: bool):
    """bool (P, V): voxels u (V, 3) (tile frame) inside the field of view of sensors at
    q_sensor (P, 3) with rotations ``world_R_sensor`` rot (P, 3, 3). limits: float32 (4,)
    tensor (a tensor, so that a compiled mask is not recompiled for every range) of the squared
    minimum and maximum ranges, cos(A) and cos^2(E): range within [min, max] and, with
    ``use_angles``, |azimuth| <= A (``y >= cos(A) rho``) and |elevation| <= E
    (``rho^2 >= cos^2(E) r^2``) in the sensor frame (y boresight)."""
    d = [u[None, :, k] - q_sensor[:, k:k + 1] for k in range(3)]  # (P, V) each
    x, y, z = ((d[0] * rot[:, 0, j:j + 1] + d[1] * rot[:, 1, j:j + 1])
               + d[2] * rot[:, 2, j:j + 1] for j in range(3))
    rng2 = x * x + y * y + z * z
    mask = (rng2 >= limits[0]) & (rng2 <= limits[1])
    if use_angles:
        rho2 = x * x + y * y
        mask = mask & (y >= limits[2] * torch.sqrt(rho2)) & (rho2 >= limits[3] * rng2)
    return mask
