"""Polygon obstacles: the scene format, the convex split, the kernels, pymunk and the verifier.

Expectations are hand-computed (a ray meeting a triangle at a known range, a car overlapping,
touching or clear of a known triangle) or come from independent geometry: shapely for the split,
the SAT and the ray casts, pymunk (a second implementation) for collision and lidar on random
polygon scenes, and the pymunk env for the batched env step by step.
"""

import itertools
import json
import math
import time

import gymnasium as gym
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon as Shape

import planners
import polamp_env  # noqa: F401
from planners.search import verify_trajectory
from planners.verify import STOP_SPEED, verify, verify_record
from polamp_env import core
from polamp_env.batched import BatchedParkingEnv
from polamp_env.render import BOX, Canvas
from polamp_env.tasks import ConfigError
from polamp_env.world import World
from scenarios import SceneError, io, kinematics
from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.polygon_lot import polygon_lot
from scenarios.polygons import check_polygon, convex_parts
from scenarios.scene import Polygon, Scene, Task

L_SHAPE = [[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]]
TRIANGLE = [[10, 0], [14, 4], [14, -4]]  # its left vertex on the x axis, pointing at the origin
P = core.car_params(VehicleLimits(), CarShape())


def star(rng, cx, cy, r_min, r_max, n):
    """A random star-shaped (so simple, usually non-convex) polygon around (cx, cy): jittered
    angles keep every gap below pi for n >= 4 (and any 3 points make a simple triangle)."""
    angles = (np.arange(n) + rng.uniform(-0.4, 0.4, n)) * 2 * math.pi / n
    radii = rng.uniform(r_min, r_max, n)
    return np.column_stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)])


def packed_with(polygons, size=(40.0, 40.0), border=False):
    return core.pack_scenes([np.zeros((0, 5))], [size], border, polygons=[[q for p in polygons for q in p.parts]])


def rect(cx, cy, theta, hl, hw):
    return np.array([cx, cy, math.cos(theta), math.sin(theta), hl, hw, math.hypot(hl, hw)])


def rect_shape(r):
    x, y, c, s, hl, hw = r[:6]
    return Shape([(x + a * hl * c - b * hw * s, y + a * hl * s + b * hw * c) for a, b in ((1, 1), (-1, 1), (-1, -1),
                                                                                        (1, -1))])


# ---------------------------------------------------------------------------- the convex split
def test_l_shape_splits_into_convex_parts_whose_union_is_the_l():
    parts = convex_parts(L_SHAPE)
    assert len(parts) == 2  # an L needs two convex pieces, and the merge finds that
    shapes = [Shape(p) for p in parts]
    for s in shapes:
        assert s.is_valid and s.convex_hull.area == pytest.approx(s.area, abs=1e-12)
        assert shapely.Polygon(s.exterior.coords).exterior.is_ccw
    union = shapely.union_all(shapes)
    assert union.symmetric_difference(Shape(L_SHAPE)).area < 1e-12
    assert shapes[0].intersection(shapes[1]).area < 1e-12  # interiors apart
    assert union.area == pytest.approx(4 + 2)


def test_random_polygons_split_exactly():
    rng = np.random.default_rng(7)
    for _ in range(40):
        points = star(rng, 0, 0, 0.5, 3.0, int(rng.integers(3, 14)))
        parts = convex_parts(points)
        shapes = [Shape(p) for p in parts]
        assert all(s.convex_hull.area - s.area < 1e-9 for s in shapes)
        assert shapely.union_all(shapes).symmetric_difference(Shape(points)).area < 1e-9
        assert sum(s.area for s in shapes) == pytest.approx(Shape(points).area, rel=1e-9)  # no overlaps
        assert len(parts) <= max(len(points) - 2, 1)  # never more than a triangulation


def test_a_convex_polygon_stays_one_part_and_clockwise_input_is_turned():
    square = [[0, 0], [0, 2], [2, 2], [2, 0]]  # clockwise, with no closing point
    (part,) = convex_parts(square)
    assert Shape(part).exterior.is_ccw and Shape(part).equals(Shape(square))
    closed = check_polygon([[0, 0], [2, 0], [2, 2], [0, 0]])  # a closing point is dropped
    assert closed.shape == (3, 2)


def greedy_merge(points):
    """The convex split by its definition, pair by pair: after each merge, the first pair (in
    index order) of parts that share an edge and whose union is convex merges, into the lower
    index, until none does. O(n^3), so for small polygons only: the reference for the heap."""
    poly = Shape(check_polygon(points))
    parts = [t for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)) if t.area > 1e-9]
    merged = True
    while merged:
        merged = False
        for i, j in itertools.combinations(range(len(parts)), 2):
            if parts[i].intersection(parts[j]).length <= 1e-9:
                continue
            union = shapely.union(parts[i], parts[j]).normalize()
            if union.geom_type == "Polygon" and union.convex_hull.area - union.area <= 1e-9 * union.area:
                parts[i], merged = union, True
                del parts[j]
                break
    return parts


def test_the_split_is_the_greedy_merge_by_its_definition():
    rng = np.random.default_rng(21)
    shapes = [star(rng, 0, 0, 0.5, 3.0, int(rng.integers(4, 60))) for _ in range(40)]
    shapes += [np.round(star(rng, 0, 0, 1, 6, int(rng.integers(5, 30)))) for _ in range(30)]  # collinear runs
    shapes += [[[0, 0], [9, 0], [9, 3], [8, 3], [8, 1], [6, 1], [6, 3], [4, 3], [4, 1], [2, 1], [2, 3], [0, 3]]]
    compared = 0
    for points in shapes:
        try:
            outline = check_polygon(points)
        except ValueError:
            continue  # a rounded star that crosses itself
        if Shape(outline).convex_hull.area - Shape(outline).area <= 1e-9 * max(1.0, Shape(outline).area):
            continue  # convex: one part, no merging
        want = [np.asarray(shapely.orient_polygons(shapely.simplify(p, 0.0)).exterior.coords)[:-1] for p in
                greedy_merge(outline)]
        got = convex_parts(outline)
        assert len(got) == len(want)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)
        compared += 1
    assert compared > 50


def test_a_2000_vertex_polygon_reads_well_under_a_second(tmp_path):
    # the split once tried every pair after every merge: 402 vertices took 34 s
    points = star(np.random.default_rng(0), 50, 50, 10, 30, 2000)
    data = _lot_dict([points.tolist()])
    data["size"] = [100, 100]
    data["tasks"] = [{"start": [2.0, 2.0, 0.0, 0.0, 0.0], "goal": [90.0, 3.0, 0.0, 0.0, 0.0]}]
    path = tmp_path / "star.json"
    path.write_text(json.dumps(data))
    started = time.process_time()
    scene = io.read(path)
    assert time.process_time() - started < 1.0
    (polygon,) = scene.polygons
    shapes = [Shape(p) for p in polygon.parts]
    assert all(s.convex_hull.area - s.area <= 1e-9 * s.area for s in shapes)
    assert shapely.union_all(shapes).symmetric_difference(Shape(points)).area < 1e-6
    assert sum(s.area for s in shapes) == pytest.approx(Shape(points).area, rel=1e-9)
    assert len(polygon.parts) < 0.6 * len(points)  # merged, far from the 1,998 triangles


@pytest.mark.parametrize("points, message", [
    ([[0, 0], [2, 2], [2, 0], [0, 2]], "intersects itself"),           # a bow tie
    ([[0, 0], [4, 0], [4, 4], [2, -1], [0, 4]], "intersects itself"),  # an edge crossing another
    ([[0, 0], [1, 1]], "at least 3 distinct points"),
    ([[0, 0], [1, 1], [1, 1]], "at least 3 distinct points"),
    ([[0, 0], [1, 1], [2, 2]], "zero area"),                           # collinear
    ([[0, 0], [1, math.nan], [0, 1]], "finite"),
    ([[0, 0], [1, math.inf], [0, 1]], "finite"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "list of \\[x, y\\] points"),
])
def test_bad_polygons_say_what_is_wrong(points, message):
    with pytest.raises(ValueError, match=message):
        Polygon(points)


# ---------------------------------------------------------------------------- the scene format
def test_boxes_only_scenes_read_and_write_as_before(tmp_path):
    import scenarios

    scene = scenarios.load("fragment3-val")
    data = io.scene_to_dict(scene)
    assert "polygons" not in data and data["version"] == 1
    again = io.scene_from_dict(json.loads(json.dumps(data)))
    assert again.polygons == () and io.scene_to_dict(again) == data


def test_polygons_round_trip_through_a_file(tmp_path):
    scene = polygon_lot()
    path = tmp_path / "lot.json.gz"
    io.write(scene, path)
    back = io.read(path)
    assert len(back.polygons) == len(scene.polygons)
    for a, b in zip(back.polygons, scene.polygons):
        np.testing.assert_array_equal(a.points, b.points)
        assert len(a.parts) == len(b.parts)
    assert list(io.scene_to_dict(back)) == ["format", "version", "name", "size", "control_period", "boxes",
                                            "polygons", "tasks", "meta"]


def _lot_dict(polygons):
    return {"format": "polamp-scene", "version": 1, "name": "t", "size": [40, 40], "control_period": 10,
            "boxes": [], "polygons": polygons, "tasks": []}


@pytest.mark.parametrize("polygons, where, message", [
    ([[[0, 0], [2, 2], [2, 0], [0, 2]]], "polygons[0]", "intersects itself"),
    ([[[1, 1], [5, 1], [5, 5]], [[0, 0], [1, 0]]], "polygons[1]", "at least 3 distinct points"),
    ([[[0, 0], [1, 1], [2, 2]]], "polygons[0]", "zero area"),
    ([[[0, 0], [1, 0], [0, "x"]]], "polygons[0][2][1]", "finite number"),
    ([[[0, 0], [1, 0], [0, 1, 2]]], "polygons[0][2]", "2 numbers"),
    ([[0, 0, 1]], "polygons[0][0]", "a list of 2 numbers, got int"),
    ({"a": 1}, "polygons", "expected list"),
])
def test_bad_polygons_in_a_file_name_where(polygons, where, message):
    with pytest.raises(SceneError, match=message) as info:
        io.scene_from_dict(_lot_dict(polygons), "lot.json")
    assert info.value.where == where


def test_a_non_finite_polygon_in_a_json_file_is_refused(tmp_path):
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(_lot_dict([[[0, 0], [1, 0], [0, float("nan")]]])))  # json writes NaN
    with pytest.raises(SceneError, match="finite"):
        io.read(path)


def test_a_start_inside_a_polygon_or_its_notch():
    u = [[26, 14], [36, 14], [36, 26], [26, 26], [26, 23], [33, 23], [33, 17], [26, 17]]
    in_notch = Task([28.5, 20.0, 0.0, 0.0, 0.0], [5.0, 5.0, 0.0, 0.0, 0.0])  # free: the U's bounding box is not
    io.check_scene(Scene("u", (40.0, 40.0), (), (in_notch,), polygons=(Polygon(u),)))
    on_arm = Task([5.0, 5.0, 0.0, 0.0, 0.0], [30.0, 15.0, 0.0, 0.0, 0.0])
    with pytest.raises(SceneError, match="goal.*overlaps polygon 0"):
        io.check_scene(Scene("u", (40.0, 40.0), (), (on_arm,), polygons=(Polygon(u),)))


# ---------------------------------------------------------------------------- the kernels, by hand
def _triangle_scene():
    return packed_with([Polygon(TRIANGLE)])


def _part(packed, m=0):
    return (packed.polys[m],)


def test_a_ray_meets_the_triangle_at_known_ranges():
    packed = _triangle_scene()
    tri = _part(packed)
    assert core.ray_poly(0.0, 0.0, 1.0, 0.0, *tri) == pytest.approx(10.0, abs=1e-12)  # its left vertex
    # from (0, 1) along +x: the edge from (10, 0) to (14, 4) is y = x - 10, met at x = 11
    assert core.ray_poly(0.0, 1.0, 1.0, 0.0, *tri) == pytest.approx(11.0, abs=1e-12)
    # straight down from (12, 10): the same edge at y = 2, 8 m below
    assert core.ray_poly(12.0, 10.0, 0.0, -1.0, *tri) == pytest.approx(8.0, abs=1e-12)
    assert core.ray_poly(0.0, 1.0, -1.0, 0.0, *tri) == math.inf  # pointing away
    assert core.ray_poly(0.0, 5.0, 1.0, 0.0, *tri) == math.inf   # passing above its top corner (y = 4)
    assert core.ray_poly(13.0, 0.0, 1.0, 0.0, *tri) == 0.0       # from inside


def test_the_lidar_sees_the_triangle_in_both_envs():
    # the triangle moved by (10, 10); the robot's body centre at (10, 11) heading east (rear axle
    # 1.25 m behind): beam 0 reads 11 m, as from (0, 1) above; beam 1 (angle a = 2 pi / 39 to the
    # left) meets the upper edge y = x - 10 where 11 + tan(a) (x - 10) = x - 10
    scene = Scene("triangle", (40.0, 20.0), polygons=(Polygon([[p[0] + 10, p[1] + 10] for p in TRIANGLE]),))
    config = {"scene": scene, "start": [8.75, 11.0, 0.0, 0.0, 0.0], "goal": [30.0, 3.0, 0.0, 0.0, 0.0],
              "border": False}
    env = gym.make("polamp-parking-v0", config=config)
    single = env.reset(seed=0)[0]
    batched = BatchedParkingEnv(1, config).reset(seed=0)[0][0]
    for obs in (single, batched):
        assert obs[0] * 20 == pytest.approx(11.0, abs=1e-5)
        a = 2 * math.pi / 39
        x = (21 - 10 * math.tan(a)) / (1 - math.tan(a))
        assert obs[1] * 20 == pytest.approx((x - 10) / math.cos(a), abs=1e-5)
    # beam 38 (2 pi / 39 to the right) meets the lower edge; where, shapely says
    beam = LineString([(10, 11), (10 + 20 * math.cos(-2 * math.pi / 39), 11 + 20 * math.sin(-2 * math.pi / 39))])
    tri = Shape([[p[0] + 10, p[1] + 10] for p in TRIANGLE])
    want = Point(10, 11).distance(beam.intersection(tri))
    for obs in (single, batched):
        assert obs[38] * 20 == pytest.approx(want, abs=1e-5)


@pytest.mark.parametrize("cx, expected", [(8.5, True), (8.0, False), (7.5, False)])
def test_a_car_overlapping_touching_or_clear_of_the_triangle(cx, expected):
    # a 4 x 2 car along the x axis: its front face at cx + 2 reaches past (10.5), exactly to (10: a
    # touch, not an overlap) or short of (9.5) the triangle's left vertex at (10, 0)
    packed = _triangle_scene()
    car = rect(cx, 0.0, 0.0, 2.0, 1.0)
    assert core.rect_poly_overlap(car, *_part(packed)) == expected
    assert core.hits_static(car, packed, 0) == expected


def test_a_car_corner_against_the_slanted_edge():
    # the car turned 45 deg with a corner pointing at the edge y = x - 10 (normal (-1, 1) / sqrt 2):
    # its corner sits sqrt(2) * ... from the centre along that normal; centre on the normal line
    # through (12, 2) at distance d: overlap iff d < the corner's reach hl * |cos| + hw * |sin| over the
    # normal, here a 2 x 1 half-size turned so its long axis is along the normal: reach 2
    packed = _triangle_scene()
    n = np.array([-1.0, 1.0]) / math.sqrt(2)
    for d, expected in ((1.9, True), (2.1, False)):
        c = np.array([12.0, 2.0]) + d * n
        car = rect(c[0], c[1], 3 * math.pi / 4, 2.0, 1.0)
        assert core.hits_static(car, packed, 0) == expected


# ---------------------------------------------------------------------------- against shapely
def test_sat_ray_and_distance_match_shapely_on_random_polygons():
    rng = np.random.default_rng(3)
    shapes = [Polygon(star(rng, rng.uniform(5, 35), rng.uniform(5, 35), 0.5, 4.0, int(rng.integers(3, 12))))
              for _ in range(25)]
    overlaps = 0
    for poly in shapes:
        packed = packed_with([poly])
        outline = Shape(poly.points)
        for _ in range(40):
            car = rect(*(poly.points.mean(0) + rng.uniform(-6, 6, 2)), rng.uniform(-math.pi, math.pi),
                       rng.uniform(0.5, 2.5), rng.uniform(0.3, 1.5))
            body = rect_shape(car)
            area, gap = body.intersection(outline).area, body.distance(outline)
            if area < 1e-7 and gap < 1e-7:
                continue  # a touch within rounding: either answer is right
            assert core.hits_static(car, packed, 0) == (area > 0), (poly.points.tolist(), car.tolist())
            overlaps += area > 0
            x, y = car[:2]
            want = min(Point(x, y).distance(Shape(p)) for p in poly.parts)
            got = min(core.point_poly_distance(x, y, *_part(packed, m)) for m in range(len(poly.parts)))
            assert got == pytest.approx(want, abs=1e-9)
            angle = rng.uniform(-math.pi, math.pi)
            d = (math.cos(angle), math.sin(angle))
            hit = LineString([(x, y), (x + 50 * d[0], y + 50 * d[1])]).intersection(outline)
            want = Point(x, y).distance(hit) if not hit.is_empty else math.inf
            got = min(core.ray_poly(x, y, *d, *_part(packed, m)) for m in range(len(poly.parts)))
            assert got == pytest.approx(want, abs=1e-9)
    assert 150 < overlaps < 850


# ---------------------------------------------------------------------------- pymunk, a second implementation
def random_polygon_scene(rng, size=(60.0, 40.0), n=14):
    polygons = []
    while len(polygons) < n:
        points = star(rng, rng.uniform(0, size[0]), rng.uniform(0, size[1]), 0.8, 5.0, int(rng.integers(3, 11)))
        try:
            polygons.append(Polygon(points))
        except ValueError:
            continue
    return tuple(polygons)


def test_pymunk_world_and_the_kernels_agree_on_random_polygon_scenes():
    rng = np.random.default_rng(11)
    size = (60.0, 40.0)
    offsets = 2 * np.pi * np.arange(39) / 39
    hits = 0
    for _ in range(4):
        polygons = random_polygon_scene(rng, size)
        parts = [q for p in polygons for q in p.parts]
        boxes = np.array([[rng.uniform(0, 60), rng.uniform(0, 40), rng.uniform(-3, 3), 3.0, 1.5] for _ in range(5)])
        packed = core.pack_scenes([boxes], [size], True, polygons=[parts])
        world = World(size, boxes, 0, (3.8, 2.0), (3.8, 2.0), True, parts)
        car = np.empty(core.RECT)
        for _ in range(300):
            state = np.array([rng.uniform(-1, 61), rng.uniform(-1, 41), rng.uniform(-math.pi, math.pi), 0.0, 0.0])
            core.car_rect(state, P, car)
            world.place_robot(kinematics.center_pose(state))
            assert core.hits_static(car, packed, 0) == world.robot_collides(False), state.tolist()
            hits += world.robot_collides(False)
            cx, cy, heading = car[0], car[1], state[2]
            if not (0 < cx < size[0] and 0 < cy < size[1]):
                continue  # pymunk's border is a thick wall, the kernels' a line: they agree inside the map
            got = np.empty(39)
            core.static_ranges(cx, cy, heading, packed, 0, 20.0, np.cos(heading + offsets), np.sin(heading + offsets),
                               got)
            want = world.lidar((cx, cy), heading + offsets, 20.0)
            np.testing.assert_allclose(got, want, atol=1e-6)
    assert 300 < hits < 1000  # both outcomes well represented


def test_batched_env_matches_pymunk_env_on_a_polygon_scene():
    rng = np.random.default_rng(5)
    size = (60.0, 40.0)
    polygons = random_polygon_scene(rng, size, n=10)
    tasks = []
    while len(tasks) < 24:
        start = [rng.uniform(3, 57), rng.uniform(3, 37), rng.uniform(-math.pi, math.pi), 0.0, 0.0]
        goal = [rng.uniform(3, 57), rng.uniform(3, 37), rng.uniform(-math.pi, math.pi), 0.0, 0.0]
        candidate = Scene("p", size, (), (Task(start, goal),), polygons=polygons)
        if not io.task_problems(candidate, 0):
            tasks.append(Task(start, goal))
    scene = Scene("polygons", size, (), tuple(tasks), polygons=polygons)
    n = len(tasks)
    config = {"scene": scene, "max_steps": 150}
    batched = BatchedParkingEnv(n, config)
    singles = [gym.make("polamp-parking-v0", config={**config, "task_index": j}) for j in range(n)]
    for j in range(n):
        batched.reset_one(j, scene.tasks[j], 0)
    obs_s = np.array([env.reset(seed=j)[0] for j, env in enumerate(singles)])
    np.testing.assert_allclose(batched.observations(), obs_s, atol=1e-5)
    alive, collisions, steps = np.ones(n, dtype=bool), 0, 0
    for _ in range(150):
        actions = np.column_stack([rng.uniform(0.0, 1.0, n), rng.uniform(-1, 1, n)])
        ob, rb, tb, trb, ib = batched.step(actions)
        for j in np.flatnonzero(alive):
            os_, rs, ts, trs, is_ = singles[j].step(actions[j])
            final = ib["final_obs"][j] if (tb[j] or trb[j]) else ob[j]
            np.testing.assert_allclose(final, os_, atol=1e-5, err_msg=f"task {j}")
            assert rb[j] == pytest.approx(rs, abs=1e-9)
            assert (tb[j], trb[j], ib["is_collision"][j]) == (ts, trs, is_["is_collision"]), j
            steps += 1
            if ts or trs:
                alive[j] = False
                collisions += is_["is_collision"]
        if not alive.any():
            break
    assert collisions >= 5 and steps >= 800, (collisions, steps)


def test_rendering_draws_the_polygons():
    scene = Scene("tri", (40.0, 20.0), polygons=(Polygon([[p[0] + 10, p[1] + 10] for p in TRIANGLE]),))
    env = gym.make("polamp-parking-v0", render_mode="rgb_array",
                   config={"scene": scene, "start": [3.0, 3.0, 0.0], "goal": [30.0, 3.0, 0.0], "show_lidar": False})
    env.reset(seed=0)
    frame = env.render()
    c = Canvas((40.0, 20.0), (frame.shape[1], frame.shape[0]), env.unwrapped.config["scaling"])
    x, y = c.px(22.0, 10.0)  # inside the triangle (10, 10), (14, 14), (14, 6) shifted: (20..24, 6..14)
    assert tuple(frame[int(y), int(x)]) == BOX
    env.close()


def test_npc_count_with_polygons_is_refused():
    scene = Scene("tri", (40.0, 20.0), polygons=(Polygon([[p[0] + 10, p[1] + 10] for p in TRIANGLE]),))
    with pytest.raises(ConfigError, match="npc_count .* polygon"):
        BatchedParkingEnv(1, {"scene": scene, "npc_count": 2})


# ---------------------------------------------------------------------------- the verifier
def drive(start, controls, limits=VehicleLimits()):
    """A trajectory (n, 8) from ``start`` under (a, omega) rows, by scenarios.kinematics.step."""
    rows, state = [], np.asarray(start, dtype=np.float64)
    for k, (a, w) in enumerate(controls):
        rows.append([k * limits.dt, *state, a, w])
        state = kinematics.step(state, a, w, limits)[0]
    rows.append([len(controls) * limits.dt, *state, 0.0, 0.0])
    return np.array(rows)


def test_the_verifier_checks_the_outline_not_its_bounding_box():
    u = [[26, 14], [36, 14], [36, 26], [26, 26], [26, 23], [33, 23], [33, 17], [26, 17]]
    # the notch: x 26..33, y 17..23; the car (2 m wide) drives east along y = 20; its nose is
    # 3.15 m ahead of the rear axle. 6 m: the nose at 29.15, inside the notch, off the outline
    # (the U's bounding box would be hit)
    traj = drive([20.0, 20.0, 0.0, 2.0, 0.0], [(0.0, 0.0)] * 30)
    goal = traj[-1, 1:4]
    ok = verify(traj, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(traj), 3)), goal, polygons=[u])
    assert ok.ok, ok.problems
    bounding_box = np.array([[31.0, 20.0, 0.0, 10.0, 12.0]])
    assert not verify(traj, (40.0, 40.0), bounding_box, np.zeros((0, len(traj), 3)), goal).ok
    deep = drive([20.0, 20.0, 0.0, 2.0, 0.0], [(0.0, 0.0)] * 55)  # 11 m: the nose at 34.15, past the U's back
    bad = verify(deep, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(deep), 3)), deep[-1, 1:4], polygons=[u])
    assert not bad.ok and "polygon 0" in bad.problems[0]


def straight(x0: float, speeds: list[float], dt: float = 0.1) -> np.ndarray:
    """A trajectory (n, 8) along y = 10, heading 0, with these speeds row by row, each row's a the
    change to the next: made by hand, not by the car model (a foreign planner's, say)."""
    x = x0 + dt * np.concatenate([[0.0], np.cumsum(speeds[1:])])
    a = np.append(np.diff(speeds) / dt, 0.0)
    n = len(speeds)
    return np.column_stack([dt * np.arange(n), x, np.full(n, 10.0), np.zeros(n), speeds, np.zeros(n), a, np.zeros(n)])


def test_a_gear_change_without_a_stop_is_refused():
    limits = VehicleLimits(v_min=-2.0)
    # +0.3 m/s, then -0.2 m/s: straight across zero in one step, with no row at rest
    jump = straight(10.0, [0.3, -0.2, -0.2, -0.2])
    result = verify(jump, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(jump), 3)), jump[-1, 1:4], limits=limits)
    assert not result.ok and result.first_bad_row == 1
    assert "changes sign" in result.problems[0] and "without a stop" in result.problems[0]
    back = straight(10.0, [-0.2, 0.3, 0.3])  # and back to forward
    result = verify(back, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(back), 3)), back[-1, 1:4], limits=limits)
    assert not result.ok and "-0.2000 to +0.3000" in result.problems[0]
    # the car model itself stops first: a = -5 from +0.3 m/s ends the step at rest, where it was
    # (not at -0.2), and the next step backs at -0.5 m/s; the verifier passes it
    model = drive([10.0, 10.0, 0.0, 0.3, 0.0], [(-5.0, 0.0), (-5.0, 0.0)] + [(0.0, 0.0)] * 4, limits)
    np.testing.assert_allclose(model[1:3, [1, 4]], [[10.0, 0.0], [9.95, -0.5]], atol=1e-12)
    result = verify(model, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(model), 3)), model[-1, 1:4],
                    limits=limits)
    assert result.ok, result.problems
    # through a stop: +0.5, 0 (a row at rest), -0.5
    stop = drive([10.0, 10.0, 0.0, 0.5, 0.0], [(-5.0, 0.0), (-5.0, 0.0)] + [(0.0, 0.0)] * 4, limits)
    assert abs(stop[1, 4]) <= STOP_SPEED and stop[2, 4] == pytest.approx(-0.5)
    result = verify(stop, (40.0, 40.0), np.zeros((0, 5)), np.zeros((0, len(stop), 3)), stop[-1, 1:4], limits=limits)
    assert result.ok, result.problems


# ---------------------------------------------------------------------------- planning
def test_a_polygon_lot_is_planned_and_verified(tmp_path):
    scene = polygon_lot()
    assert any(len(p.parts) > 1 for p in scene.polygons)  # some are non-convex
    problem = planners.Problem.from_scene(scene, 1)
    # bounded by expansions, not wall time: a cold kernel compile on a loaded machine outlasted 20 s
    result = planners.plan(problem, "astar-cmp", time_limit=None, max_samples=5000)
    assert result.success, result.message
    assert verify_trajectory(result.trajectory, problem).ok
    record = result.to_json(problem, tmp_path / "plan.json")
    assert len(record["scene"]["polygons"]) == len(scene.polygons)
    assert verify_record(json.loads((tmp_path / "plan.json").read_text())).ok


def test_a_goal_in_a_polygon_is_refused_by_the_problem():
    scene = polygon_lot()
    with pytest.raises(planners.PlanningError, match="inside an obstacle"):
        planners.Problem(scene, scene.tasks[0].start, [31.0, 15.0, 0.0])  # on the U's lower arm
