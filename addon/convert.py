"""numpy conversions between Blender's data layout and the engine's. No bpy here.

- Blender stores attributes per vertex and per face corner ("loop"); the engine takes one value
  per vertex. Corners are made vertices by splitting a vertex only where the corners that share
  it disagree (normal, UV, lightmap UV), so an unsplit mesh keeps its connectivity, which the
  xatlas unwrap needs to make charts larger than one triangle.
- Units are Blender's (metres) and the engine takes them as they are; the world is Z-up, which
  the engine does not mind.
- Blender's image pixels run bottom-up; the engine's images run top-down (row 0 = top).
"""
import math

import numpy as np


def matrix(m) -> np.ndarray:
    """A 4×4 mathutils matrix (or nested sequence) as float64 numpy, rows as in Blender."""
    a = np.array([list(r) for r in m], dtype=np.float64)
    if a.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {a.shape}")
    return a


def transform_points(points: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(N, 3) points by a 4×4 affine matrix, as float32."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return (p @ m[:3, :3].T + m[:3, 3]).astype(np.float32)


def transform_normals(normals: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(N, 3) normals by the inverse transpose of the matrix's 3×3 part, renormalised. Zero
    normals stay zero (the engine falls back to the face normal there)."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    lin = m[:3, :3]
    if abs(np.linalg.det(lin)) < 1e-300:
        return n.astype(np.float32)
    out = n @ np.linalg.inv(lin)  # (M^-T n^T)^T = n M^-1
    length = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.divide(out, length, out=np.zeros_like(out), where=length > 0)
    return out.astype(np.float32)


def mirrors(m: np.ndarray) -> bool:
    """Whether the matrix flips handedness (negative scale): triangles must then be wound the
    other way to keep their front side."""
    return float(np.linalg.det(m[:3, :3])) < 0.0


def split_corners(corner_vertex: np.ndarray, *attributes) -> tuple:
    """Corners → vertices. `corner_vertex` (L,) is the vertex of each corner, `attributes` are
    per-corner arrays (L, k) or None. Returns `(representative, vertex_of_corner)`: for every
    output vertex the first corner that made it (L' ≤ L), and for every corner its output vertex.
    Two corners become one vertex exactly when their vertex and every attribute are equal."""
    cv = np.asarray(corner_vertex, dtype=np.int64).reshape(-1)
    cols = [cv.astype(np.float64)[:, None]]
    for a in attributes:
        if a is not None:
            a = np.asarray(a, dtype=np.float32)
            cols.append(a.reshape(len(cv), -1).astype(np.float64))
    if len(cv) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    key = np.ascontiguousarray(np.concatenate(cols, axis=1))
    key[key == 0.0] = 0.0  # -0.0 and 0.0 are the same attribute value
    rows = key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).reshape(-1)
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    # Number the vertices in the order their first corner appears (stable, readable output).
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return first[order], rank[inverse.reshape(-1)]


def wind(tri_corners: np.ndarray, flip: bool) -> np.ndarray:
    """Triangle corners (M, 3), reversed in winding when `flip`."""
    t = np.asarray(tri_corners).reshape(-1, 3)
    return t[:, [0, 2, 1]] if flip else t


def corner_uvs(tri_corners: np.ndarray, tri_uvs: np.ndarray, corner_count: int) -> tuple:
    """Per-triangle-corner UVs (M, 3, 2) as a per-corner UV layer (L, 2) (NaN rows: triangles
    with no place, whose corners are left to the others). Returns the layer and
    the number of corners that two triangles gave different UVs (a face the unwrap cut through
    its inside, which a face-corner layer cannot hold; the first triangle's value is kept)."""
    t = np.asarray(tri_corners, dtype=np.int64).reshape(-1)
    uv = np.asarray(tri_uvs, dtype=np.float32).reshape(-1, 2)
    if len(t) != len(uv):
        raise ValueError(f"{len(uv) // 3} triangles of UVs for {len(t) // 3} triangles")
    out = np.zeros((corner_count, 2), np.float32)
    # Triangles the bake dropped (degenerate) have NaN UVs: their corners take what the other
    # triangles there give them.
    placed = np.repeat(np.all(np.isfinite(uv.reshape(-1, 6)), axis=1), 3)
    t, uv = t[placed], uv[placed]
    # Reverse order so that the first triangle's write lands last and wins.
    out[t[::-1]] = uv[::-1]
    conflicts = np.any(np.abs(out[t] - uv) > 1e-6, axis=1)
    return out, int(len(np.unique(t[conflicts])))


def pixels_top_down(flat: np.ndarray, width: int, height: int, channels: int = 4) -> np.ndarray:
    """Blender's flat, bottom-up pixel buffer as an (H, W, C) array with row 0 at the top."""
    a = np.asarray(flat, dtype=np.float32).reshape(height, width, channels)
    return np.ascontiguousarray(a[::-1])


def pixels_bottom_up(image: np.ndarray) -> np.ndarray:
    """The inverse of `pixels_top_down`, flattened (RGB images get A = 1)."""
    a = np.asarray(image, dtype=np.float32)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], axis=2)
    return np.ascontiguousarray(a[::-1]).reshape(-1)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function, inverted (colour channels only; alpha is left alone)."""
    a = np.asarray(c, dtype=np.float32)
    rgb = a[..., :3]
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((np.maximum(rgb, 0.04045) + 0.055) / 1.055) ** 2.4)
    out = a.copy()
    out[..., :3] = lin
    return out


def direction_of(m: np.ndarray) -> tuple:
    """The −Z axis of a matrix_world, normalised: where a spot, sun or area light points."""
    d = -np.asarray(m, dtype=np.float64)[:3, 2]
    n = np.linalg.norm(d)
    if n == 0.0:
        raise ValueError("the light's matrix has no Z axis (zero scale)")
    return tuple(float(x) for x in d / n)


def position_of(m: np.ndarray) -> tuple:
    return tuple(float(x) for x in np.asarray(m, dtype=np.float64)[:3, 3])


def area_light_area(m: np.ndarray, shape: str, size: float, size_y: float) -> float:
    """World-space area of an area light (for lights whose power is not normalised by area)."""
    sx = size * float(np.linalg.norm(np.asarray(m)[:3, 0]))
    sy = (size if shape in ("SQUARE", "DISK") else size_y) * float(np.linalg.norm(np.asarray(m)[:3, 1]))
    return sx * sy * (math.pi / 4.0 if shape in ("DISK", "ELLIPSE") else 1.0)


#: Where each engine phase sits in the whole bake, for one monotonic progress bar (in the
#: engine's order; the unwrap only runs for meshes without lightmap UVs, and on a level it is a
#: large share of a draft bake).
PHASE_SPANS = {
    "prepare": (0.0, 0.02),
    "unwrap": (0.02, 0.20),
    "kdtree": (0.20, 0.22),
    "photons": (0.22, 0.28),
    "caustic photons": (0.28, 0.33),
    "texels": (0.33, 0.40),
    "direct": (0.40, 0.50),
    "indirect": (0.50, 0.85),
    "sky": (0.85, 0.95),
    "gather": (0.50, 0.95),
    "caustics": (0.95, 0.99),
    "done": (1.0, 1.0),
}

PHASE_LABELS = {
    "prepare": "Preparing",
    "unwrap": "Unwrapping",
    "kdtree": "Building the kd-tree",
    "photons": "Tracing photons",
    "caustic photons": "Tracing caustic photons",
    "texels": "Lightmap texels",
    "direct": "Direct light",
    "indirect": "Indirect light",
    "sky": "Sky light",
    "gather": "Final gather",
    "caustics": "Caustics",
    "done": "Done",
}


class Progress:
    """Folds the engine's `(phase, fraction)` reports into one overall fraction that never goes
    back (the gather's coarse-to-fine passes restart their own fraction)."""

    def __init__(self):
        self.phase = ""
        self.fraction = 0.0
        self.overall = 0.0

    def update(self, phase: str, fraction: float) -> float:
        lo, hi = PHASE_SPANS.get(phase, (self.overall, self.overall))
        f = min(max(float(fraction), 0.0), 1.0)
        self.phase, self.fraction = phase, f
        self.overall = max(self.overall, lo + (hi - lo) * f)
        return self.overall

    def text(self) -> str:
        label = PHASE_LABELS.get(self.phase, self.phase.capitalize() if self.phase else "Starting")
        return f"{label} {self.fraction * 100:.0f} %"
