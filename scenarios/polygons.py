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

import heapq
import math
from collections import defaultdict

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
    return split_convex(check_polygon(points))


def split_convex(outline: np.ndarray) -> list[np.ndarray]:
    """:func:`convex_parts` of an outline :func:`check_polygon` has already returned."""
    poly = Polygon(outline)
    if poly.convex_hull.area - poly.area <= AREA_TOL * max(1.0, poly.area):
        return _rings(np.array([poly]))
    triangles = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    keep = shapely.area(triangles) > AREA_TOL
    return _rings(_merge_convex(triangles[keep], _neighbours(triangles, keep)))


def _neighbours(triangles: np.ndarray, keep: np.ndarray) -> list[dict[int, float]]:
    """For each kept triangle (numbered among the kept ones), the kept triangles it may share an
    edge with, and the length they share in the triangulation: those across one of its edges
    (a length > 0), and those across a chain of dropped slivers (0: only shapely can tell)."""
    corners = shapely.get_coordinates(shapely.get_exterior_ring(triangles)).reshape(len(triangles), 4, 2)[:, :3]
    points, ids = np.unique(corners.reshape(-1, 2), axis=0, return_inverse=True)
    ids = ids.reshape(-1, 3)
    by_edge: dict[tuple[int, int], list[int]] = defaultdict(list)
    for t, (p, q, r) in enumerate(ids.tolist()):
        for a, b in ((p, q), (q, r), (r, p)):
            by_edge[(a, b) if a < b else (b, a)].append(t)
    number = np.cumsum(keep) - 1  # a kept triangle's number among the kept ones
    out: list[dict[int, float]] = [{} for _ in range(int(keep.sum()))]
    across: list[list[int]] = [[] for _ in range(len(triangles))]
    for (a, b), ts in by_edge.items():
        length = math.dist(points[a], points[b])
        for t in ts:
            for u in ts:
                if t != u:
                    across[t].append(u)
                    if keep[t] and keep[u]:
                        out[number[t]][number[u]] = out[number[t]].get(number[u], 0.0) + length
    seen = keep.copy()
    for start in np.flatnonzero(~keep):
        if seen[start]:
            continue
        seen[start], stack, touching = True, [start], set()
        while stack:  # the slivers connected to this one, and the kept triangles around them
            for u in across[stack.pop()]:
                if keep[u]:
                    touching.add(int(number[u]))
                elif not seen[u]:
                    seen[u] = True
                    stack.append(u)
        for t in touching:
            for u in touching - {t}:
                out[t].setdefault(u, 0.0)
    return out


def _merge_convex(parts: np.ndarray, neighbours: list[dict[int, float]]) -> np.ndarray:
    """Greedily merge pairs of parts that share an edge while the union stays convex.

    Each merge is the first such pair in index order (the merged part takes the lower index),
    as if every pair were tried again after each merge. A heap of neighbouring pairs finds it
    in O(n log n) instead of O(n^3): a pair refused stays refused until one of its parts grows.
    Unions are made in batches: all first pairs in one call, then after each merge the new
    part's pairs, keyed by the parts' versions."""
    parts = parts.copy()
    alive, version = np.ones(len(parts), dtype=bool), [0] * len(parts)
    pairs = [(i, j) for i, near in enumerate(neighbours) for j in near if i < j]
    unions = {(i, j, 0, 0): u for (i, j), u in _convex_unions(parts, pairs, neighbours).items()}
    heap = [(i, j, 0, 0) for i, j in pairs]
    heapq.heapify(heap)
    while heap:
        i, j, vi, vj = key = heapq.heappop(heap)
        union = unions.pop(key, None)
        if union is None or not (alive[i] and alive[j]) or (version[i], version[j]) != (vi, vj):
            continue  # not convex, or a part merged since (its new pairs are on the heap)
        parts[i], alive[j], version[i] = union, False, version[i] + 1
        near = neighbours[i]
        for k, length in neighbours[j].items():
            near[k] = near.get(k, 0.0) + length
        near.pop(i, None), near.pop(j, None)
        neighbours[j] = {}
        for k, length in near.items():
            neighbours[k].pop(j, None)
            neighbours[k][i] = length
        pairs = [(min(i, k), max(i, k)) for k in near]
        for (a, b), u in _convex_unions(parts, pairs, neighbours).items():
            unions[(a, b, version[a], version[b])] = u
        for a, b in pairs:
            heapq.heappush(heap, (a, b, version[a], version[b]))
    return parts[alive]


def _convex_unions(parts: np.ndarray, pairs: list[tuple[int, int]],
                   neighbours: list[dict[int, float]]) -> dict[tuple[int, int], Polygon]:
    """The normalised union of each pair of parts that shares an edge and whose union is convex
    (in one vectorised call); a pair joined only across slivers is asked of shapely."""
    shared = [(i, j) for i, j in pairs
              if neighbours[i][j] > 1e-9 or parts[i].intersection(parts[j]).length > 1e-9]
    if not shared:
        return {}
    ii, jj = np.array(shared).T
    unions = shapely.normalize(shapely.union(parts[ii], parts[jj]))
    return {pair: u for pair, u, ok in zip(shared, unions, _convex(unions)) if ok}


def _convex(shapes: np.ndarray) -> np.ndarray:
    """Whether each geometry is one polygon that is convex (up to AREA_TOL of its area)."""
    area = shapely.area(shapes)
    return (shapely.get_type_id(shapes) == 3) & (shapely.area(shapely.convex_hull(shapes)) - area <= AREA_TOL * area)


def _rings(parts: np.ndarray) -> list[np.ndarray]:
    """Convex polygons' vertices, counter-clockwise, without repeated or collinear ones."""
    rings = shapely.get_exterior_ring(shapely.orient_polygons(shapely.simplify(parts, 0.0)))
    coords, ccw = shapely.get_coordinates(rings), shapely.is_ccw(rings)
    ends = np.cumsum(shapely.get_num_coordinates(rings))
    return [coords[start:end - 1] if up else coords[start:end - 1][::-1].copy()
            for start, end, up in zip(np.r_[0, ends[:-1]], ends, ccw)]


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
