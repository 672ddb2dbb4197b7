"""`Scene`: primitives with materials, the robot's drive path, YAML round trip, scatterers.

A scene is world-frame (z up, floor at z = 0 for the generated ones). ``path`` is a closed loop
of waypoints (K, 2) in the floor plane that the robot drives along, its corners rounded with
``turn_radius`` (see `dreampcd.sim.trajectory`); ``body_height`` is the height of the body
(camera) frame above the floor.

YAML layout (``scene.yaml``, loadable with `Scene.from_yaml`)::

    name: my-room
    body_height: 0.35
    turn_radius: 0.6
    path: [[1.5, 1.5], [6.5, 1.5], [6.5, 4.5], [1.5, 4.5]]
    primitives:
      - {type: rectangle, center: [4, 0, 1.5], axis_u: [1, 0, 0], axis_v: [0, 0, 1],
         size: [8, 3], material: concrete, multipath: true}
      - {type: box, center: [3, 3, 0.4], size: [1.2, 0.6, 0.8], yaw: 0.3, material: wood}
      - {type: cylinder, base: [5, 2, 0], radius: 0.2, height: 1.7, material: human}
      - {type: point, position: [4, 3, 1.0], rcs_m2: 2.0, material: metal}

A material is a library name (`dreampcd.sim.materials.MATERIALS`) or a mapping of its fields.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import yaml

from dreampcd._io import atomic_write_text, read_yaml
from dreampcd.errors import ConfigError
from dreampcd.sim.materials import Material
from dreampcd.sim.primitives import Primitive, primitive_from_dict
from dreampcd.sim.raycast import RayCaster


@dataclass
class Scatterers:
    """The radar's view of a scene: point scatterers sampled on its surfaces.

    positions float64 (M, 3) world m; normals float64 (M, 3) (zero for isotropic ones);
    weight float64 (M,): surface area m^2 (surface scatterers) or radar cross-section m^2
    (isotropic: edges, point reflectors); isotropic bool (M,); material int64 (M,) index into
    ``materials``; owner int64 (M,) primitive index; phase float64 (M,) rad, the random speckle
    phase fixed per scene.
    """

    positions: np.ndarray
    normals: np.ndarray
    weight: np.ndarray
    isotropic: np.ndarray
    material: np.ndarray
    owner: np.ndarray
    phase: np.ndarray
    materials: list[Material]

    def __len__(self) -> int:
        return len(self.positions)

    def material_table(self, field_name: str) -> np.ndarray:
        """float64 (M,): one material field for every scatterer."""
        table = np.array([getattr(m, field_name) for m in self.materials], np.float64)
        return table[self.material]


@dataclass
class Scene:
    """Primitives, drive path and body height of a simulated world (see the module docstring)."""

    name: str
    primitives: list[Primitive]
    path: np.ndarray
    turn_radius: float = 0.6
    body_height: float = 0.35
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = np.asarray(self.path, np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
            raise ConfigError(f"scene {self.name!r}: path must be a list of at least 2 [x, y] "
                              f"waypoints, got shape {p.shape}")
        self.path = p
        if self.turn_radius < 0 or self.body_height < 0:
            raise ConfigError(f"scene {self.name!r}: turn_radius and body_height must be >= 0")

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict:
        return {"name": self.name, "body_height": float(self.body_height),
                "turn_radius": float(self.turn_radius), "path": self.path.tolist(),
                "metadata": dict(self.metadata),
                "primitives": [p.to_dict() for p in self.primitives]}

    @classmethod
    def from_dict(cls, data: dict, source: str = "<scene>") -> Scene:
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: a scene must be a mapping, got {type(data).__name__}")
        for key in ("primitives", "path"):
            if key not in data:
                raise ConfigError(f"{source}: scene is missing the key {key!r}")
        prims = [primitive_from_dict(p, f"{source}: primitives[{i}]")
                 for i, p in enumerate(data["primitives"])]
        try:
            return cls(str(data.get("name", "custom")), prims, data["path"],
                       float(data.get("turn_radius", 0.6)), float(data.get("body_height", 0.35)),
                       dict(data.get("metadata") or {}))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: invalid scene: {exc}") from None

    def to_yaml_text(self) -> str:
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    def to_yaml(self, path: str | os.PathLike) -> None:
        atomic_write_text(path, self.to_yaml_text())

    @classmethod
    def from_yaml(cls, path: str | os.PathLike) -> Scene:
        return cls.from_dict(read_yaml(path, "scene"), str(path))

    # ---------------------------------------------------------------- geometry
    @cached_property
    def raycaster(self) -> RayCaster:
        return RayCaster(self.primitives)

    def mirrors(self) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float, float, float]]:
        """Multipath mirror surfaces: (primitive index, centre, axis_u, axis_v, half_u, half_v,
        amplitude reflection coefficient) of each rectangle marked ``multipath``."""
        out = []
        for i, p in enumerate(self.primitives):
            if p.kind == "rectangle" and p.multipath and p.material.mirror_coefficient > 0:
                out.append((i, p.center, p.axis_u, p.axis_v, p.size[0] / 2, p.size[1] / 2,
                            p.material.mirror_coefficient))
        return out

    def surface_points(self, spacing: float = 0.03, seed: int = 0) -> np.ndarray:
        """float32 (P, 3): a dense jittered sampling of every surface (world frame, m)."""
        rng = np.random.default_rng(seed)
        parts = [p.sample_surface(spacing, rng)[0] for p in self.primitives if p.kind != "point"]
        pts = [p.position[None] for p in self.primitives if p.kind == "point"]
        return np.concatenate(parts + pts).astype(np.float32) if parts or pts else np.zeros(
            (0, 3), np.float32)

    def scatterers(self, spacing: float = 0.1, seed: int = 0) -> Scatterers:
        """Radar scatterers: a jittered grid on every surface (one per ``spacing`` x
        ``spacing`` cell), points every ``spacing`` along sharp edges, and the point reflectors.
        The speckle phases and the jitter come from ``seed``."""
        if spacing <= 0:
            raise ConfigError(f"scatterer spacing must be > 0, got {spacing}")
        rng = np.random.default_rng(seed)
        materials: list[Material] = []
        pos, nrm, wgt, iso, mat, own = [], [], [], [], [], []

        def material_index(m: Material) -> int:
            if m not in materials:
                materials.append(m)
            return materials.index(m)

        total = 0
        for i, prim in enumerate(self.primitives):
            mi = material_index(prim.material)
            before = total
            if prim.kind == "point":
                pos.append(prim.position[None])
                nrm.append(np.zeros((1, 3)))
                wgt.append(np.array([prim.rcs_m2]))
                iso.append(np.ones(1, bool))
            else:
                p, n, a = prim.sample_surface(spacing, rng)
                pos.append(p)
                nrm.append(n)
                wgt.append(a)
                iso.append(np.zeros(len(p), bool))
                segs = prim.edge_segments()
                if len(segs) and prim.material.edge_strength > 0:
                    lengths = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
                    counts = np.maximum(1, np.ceil(lengths / spacing).astype(int))
                    seg_of = np.repeat(np.arange(len(segs)), counts)
                    frac = (np.concatenate([np.arange(c) for c in counts]) + rng.uniform(
                        0, 1, counts.sum())) / counts[seg_of]
                    ep = segs[seg_of, 0] + frac[:, None] * (segs[seg_of, 1] - segs[seg_of, 0])
                    pos.append(ep)
                    nrm.append(np.zeros_like(ep))
                    wgt.append(prim.material.edge_strength * lengths[seg_of] / counts[seg_of])
                    iso.append(np.ones(len(ep), bool))
            total = sum(len(x) for x in pos)
            mat.append(np.full(total - before, mi))
            own.append(np.full(total - before, i))
        positions = np.concatenate(pos) if pos else np.zeros((0, 3))
        return Scatterers(positions, np.concatenate(nrm) if nrm else np.zeros((0, 3)),
                          np.concatenate(wgt) if wgt else np.zeros(0),
                          np.concatenate(iso) if iso else np.zeros(0, bool),
                          np.concatenate(mat).astype(np.int64) if mat else np.zeros(0, np.int64),
                          np.concatenate(own).astype(np.int64) if own else np.zeros(0, np.int64),
                          rng.uniform(0, 2 * np.pi, len(positions)), materials)
