"""Polygon obstacles: checking a drawn outline and splitting it into convex parts.

The simulator's kernels, pymunk and the lidar only know convex shapes, while real lot maps draw
kerbs, islands and buildings as arbitrary simple polygons. So a polygon is checked once here
(at least 3 distinct points, finite, simple, not of zero area) and split into convex parts
whose union is the polygon: shapely's constrained Delaunay triangulation, then neighbouring
parts merged while their union stays convex (Hertel and Mehlhorn's greedy merge), which leaves
few parts for the collision and lidar loops. Every part is returned counter-clockwise without
repeated or collinear points.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

AREA_TOL = 1e-9  # m^2: a polygon or part smaller than this has no area


def check_polygon(points) -> np.ndarray:
    """The outline ``points`` (k, 2) as a counter-clockwise float array, or ValueError saying
    what is wrong: fewer than 3 distinct points, non-finite numbers, a self-intersecting
    outline, or zero area (all points on a line)."""
    arr = np.asarray(points, dtype=np.float64) if _is_numeric(points) else None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"a polygon must be a list of [x, y] points, got {_describe(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"a polygon's points must be finite numbers, got {arr.tolist()}")
    if len(arr) > 1 and np.array_equal(arr[0], arr[-1]):
        arr = arr[:-1]  # a closing point repeating the first one is allowed
    keep = np.ones(len(arr), dtype=bool)
    keep[1:] = np.any(arr[1:] != arr[:-1], axis=1)  # repeated consecutive points
    arr = arr[keep]
    if len(arr) < 3:
        raise ValueError(f"a polygon needs at least 3 distinct points, got {len(arr)}: {arr.tolist()}")
    if shapely.MultiPoint(arr).convex_hull.area <= AREA_TOL:
        raise ValueError(f"the polygon {_short(arr)} has zero area (its points lie on one line)")
    if not LineString(np.vstack([arr, arr[:1]])).is_simple:
        raise ValueError(f"the polygon {_short(arr)} intersects itself "
                         f"({shapely.is_valid_reason(Polygon(arr))}); draw its outline without crossings")
    return arr[::-1].copy() if _signed_area(arr) < 0 else arr


def convex_parts(points) -> list[np.ndarray]:
    """Convex polygons (each (m, 2), counter-clockwise) whose union is the polygon ``points``
    and whose interiors do not overlap; one part when it is convex already."""
    arr = check_polygon(points)
    poly = Polygon(arr)
    if poly.convex_hull.area - poly.area <= AREA_TOL * max(1.0, poly.area):
        return [_ring(poly)]
    triangles = [t for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)) if t.area > AREA_TOL]
    parts = _merge_convex(triangles)
    return [_ring(p) for p in parts]


def _merge_convex(parts: list[Polygon]) -> list[Polygon]:
    """Greedily merge pairs of parts that share an edge while the union stays convex."""
    parts = list(parts)
    merged = True
    while merged:
        merged = False
        for i in range(len(parts)):
            for j in range(i + 1, len(parts)):
                shared = parts[i].intersection(parts[j])
                if shared.length <= 1e-9:  # a corner or nothing in common
                    continue
                union = shapely.union(parts[i], parts[j]).normalize()
                if union.geom_type == "Polygon" and union.convex_hull.area - union.area <= AREA_TOL * union.area:
                    parts[i] = union
                    del parts[j]
                    merged = True
                    break
            if merged:
                break
    return parts


def _ring(poly: Polygon) -> np.ndarray:
    """A convex polygon's vertices, counter-clockwise, without repeated or collinear ones."""
    ring = shapely.orient_polygons(shapely.simplify(poly, 0.0)).exterior.coords
    pts = np.asarray(ring, dtype=np.float64)[:-1]
    return pts if _signed_area(pts) > 0 else pts[::-1].copy()


def _signed_area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _is_numeric(points) -> bool:
    try:
        arr = np.asarray(points)
    except (TypeError, ValueError):
        return False
    return arr.dtype.kind in "iuf"


def _describe(points) -> str:
    try:
        return f"shape {np.shape(points)}"
    except ValueError:
        return "a ragged list"


def _short(arr: np.ndarray) -> str:
    text = str(np.round(arr, 3).tolist())
    return text if len(text) < 120 else text[:117] + "..."
