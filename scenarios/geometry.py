"""Rectangle tests the loaders and generators need, vectorised with numpy.

Cars and boxes are all rectangles, so the separating-axis test is exact and cheap; it lets
the generators reject thousands of candidate poses and NPC trajectories at once. Polygon
obstacles are convex parts (``scenarios.polygons``), tested pair by pair (``convex_overlap``). The tests
check the results independently with shapely.
"""

from __future__ import annotations

import numpy as np

from scenarios.kinematics import CarShape, box_corners, center_pose


def _axes(corners: np.ndarray) -> np.ndarray:
    """Unit edge normals ``(..., 2, 2)`` of rectangles given by corners ``(..., 4, 2)``."""
    edges = np.stack([corners[..., 1, :] - corners[..., 0, :], corners[..., 3, :] - corners[..., 0, :]], axis=-2)
    return edges / np.linalg.norm(edges, axis=-1, keepdims=True)


def rects_overlap(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Whether rectangles ``a`` and ``b`` (corners ``(..., 4, 2)``, broadcast) share interior.

    Touching edges do not count (a gap of ``tol`` or less is a touch, not an overlap).
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    axes = np.concatenate([_axes(a), _axes(b)], axis=-2)          # (..., 4, 2)
    pa = np.einsum("...kd,...cd->...kc", axes, a)                 # (..., 4 axes, 4 corners)
    pb = np.einsum("...kd,...cd->...kc", axes, b)
    separated = (pa.max(-1) <= pb.min(-1) + tol) | (pb.max(-1) <= pa.min(-1) + tol)
    return ~separated.any(-1)


def convex_overlap(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether convex polygons ``a`` (k, 2) and ``b`` (m, 2), vertices in order, share interior
    (touching, a gap of ``tol`` or less, is not overlapping): the separating-axis test over
    both polygons' edge normals."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.column_stack([-edges[:, 1], edges[:, 0]])
        normals = normals[np.linalg.norm(normals, axis=1) > 0]
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(0) <= pb.min(0) + tol) | (pb.max(0) <= pa.min(0) + tol)):
            return False
    return True


def inside_map(corners: np.ndarray, size: tuple[float, float], margin: float = 0.0) -> np.ndarray:
    """Whether all corners ``(..., 4, 2)`` lie in [margin, W - margin] x [margin, H - margin]."""
    corners = np.asarray(corners, dtype=np.float64)
    lo = margin - 1e-9
    x, y = corners[..., 0], corners[..., 1]
    return ((x >= lo) & (x <= size[0] - lo) & (y >= lo) & (y <= size[1] - lo)).all(-1)


def segment_point_distance(p0: np.ndarray, p1: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance from ``points`` ``(..., 2)`` to the segment p0-p1."""
    p0, p1, points = (np.asarray(p, dtype=np.float64) for p in (p0, p1, points))
    d = p1 - p0
    t = np.clip(((points - p0) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (p0 + t[..., None] * d), axis=-1)


def corners_of(boxes) -> np.ndarray:
    """Corners ``(n, 4, 2)`` of a sequence of :class:`~scenarios.scene.Box` (or an ``(n, 5)`` array)."""
    arr = np.array([b.as_array() if hasattr(b, "as_array") else b for b in boxes], dtype=np.float64).reshape(-1, 5)
    return box_corners(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4])


def car_rect(state: np.ndarray, clearance: float = 0.0, shape: CarShape = CarShape()) -> np.ndarray:
    """Corners ``(..., 4, 2)`` of the car body at ``state`` grown by ``clearance`` on every side."""
    c = center_pose(state, shape)
    return box_corners(c[..., 0], c[..., 1], c[..., 2], shape.length + 2 * clearance, shape.width + 2 * clearance)


def hits_any(rects: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Whether each rectangle of ``rects`` (corners ``(..., 4, 2)``) overlaps any of ``others``
    (``(b, 4, 2)``); a circle test first keeps the exact test to the pairs that are close."""
    rects = np.asarray(rects, dtype=np.float64)
    lead = rects.shape[:-2]
    flat = rects.reshape(-1, 4, 2)
    out = np.zeros(len(flat), dtype=bool)
    if len(others) == 0 or len(flat) == 0:
        return out.reshape(lead)
    ca, cb = flat.mean(1), others.mean(1)
    ra = np.linalg.norm(flat[:, 0] - ca, axis=-1)
    rb = np.linalg.norm(others[:, 0] - cb, axis=-1)
    near = np.linalg.norm(ca[:, None] - cb[None], axis=-1) < ra[:, None] + rb[None]
    i, j = np.nonzero(near)
    if len(i):
        out[i[rects_overlap(flat[i], others[j])]] = True
    return out.reshape(lead)
