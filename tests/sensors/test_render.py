"""The renderer: what each camera sees, near-plane clipping, markings, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from highway_env.road.lane import LineType

from php_cli.sensors.boxes import _clip_near
from php_cli.sensors.camera import CameraRig, project
from php_cli.sensors.render import RenderConfig, compose_views, render_views
from php_cli.sensors.testing import crossroads_scene, straight_road_scene, vehicle
from php_cli.sensors.weather import Weather, get_weather
from php_cli.world.scene import SIGNAL_GREEN, SIGNAL_RED, AgentSet

RIG = CameraRig.default()
QUIET = Weather("Test", noise_sigma=0.0)  # clear noon without sensor noise: pixel-exact comparisons
OVERCAST = replace(QUIET, sun=(0.0, 0.0, 0.0))  # no sun: no shadow beside the boxes


def render(scene, weather: Weather = QUIET, seed: int = 0, **config) -> dict[str, np.ndarray]:
    return render_views(scene, RIG, weather, np.random.default_rng(seed), RenderConfig(**config) if config else None)


def centre_changed(a: np.ndarray, b: np.ndarray, half: int = 30) -> float:
    """Fraction of pixels in the central square that differ by more than a little."""
    c = a.shape[0] // 2
    d = np.abs(a[c - half : c + half, c - half : c + half].astype(int) - b[c - half : c + half, c - half : c + half])
    return float((d.max(axis=-1) > 12).mean())


def test_views_are_rgb_images_in_rig_order():
    views = render(straight_road_scene())
    assert list(views) == RIG.names
    for img in views.values():
        assert img.shape == (224, 224, 3) and img.dtype == np.uint8


def test_image_size_is_configurable():
    rig = CameraRig.default(width=160, height=96, fov=100.0)
    views = render_views(straight_road_scene(), rig, QUIET, np.random.default_rng(0))
    assert all(v.shape == (96, 160, 3) for v in views.values())


def test_sky_above_and_road_below():
    front = render(straight_road_scene())["front"].astype(int)
    sky, road = front[10, 112], front[200, 112]
    assert sky[2] > sky[0] + 40  # blue
    assert abs(road[0] - road[2]) < 20 and road.mean() < sky.mean()  # grey, darker


def test_front_sees_a_car_ahead_and_back_one_behind():
    empty = render(straight_road_scene())
    ahead = render(straight_road_scene(agents=[vehicle(15.0, -5.25)]))
    behind = render(straight_road_scene(agents=[vehicle(-15.0, -5.25)]))
    assert centre_changed(empty["front"], ahead["front"]) > 0.03
    assert centre_changed(empty["back"], behind["back"]) > 0.03
    # A car behind leaves the front view untouched, and one ahead the back view.
    np.testing.assert_array_equal(empty["front"], behind["front"])
    np.testing.assert_array_equal(empty["back"], ahead["back"])


def test_side_cameras_see_cars_beside():
    empty = render(straight_road_scene())
    left = render(straight_road_scene(agents=[vehicle(0.5, 4.0, np.pi)]))
    assert centre_changed(empty["left"], left["left"]) > 0.03
    np.testing.assert_array_equal(empty["right"], left["right"])


def test_the_box_lands_where_the_pinhole_model_puts_it():
    scene = straight_road_scene(agents=[vehicle(20.0, -5.25, length=4.0, height=1.5)])
    cam = RIG["front"]
    empty, img = render(straight_road_scene(), OVERCAST)["front"], render(scene, OVERCAST)["front"]
    changed = np.abs(img.astype(int) - empty).max(axis=-1) > 12
    # The car's rear face, 18 m ahead: its corners in the image.
    rear = np.array([[18.0, -5.25 + 0.95, 0.0], [18.0, -5.25 - 0.95, 0.0], [18.0, -5.25, 0.9 * 1.5]])
    uv, _ = project(rear, scene.ego_pose, cam)
    u0, u1 = sorted(uv[:2, 0])
    v_top, v_bottom = uv[2, 1], uv[0, 1]
    rows, cols = np.nonzero(changed)
    assert u0 - 2 <= cols.min() and cols.max() <= u1 + 2
    assert rows.max() <= v_bottom + 2 and rows.min() >= v_top - 12  # the cabin rises above the body


def test_lane_markings_are_where_the_lane_edges_are():
    scene = straight_road_scene(forward=1, backward=0, outer_line=LineType.CONTINUOUS_LINE)
    cam = RIG["front"]
    img = render(scene)["front"].astype(int)
    lane_y = scene.ego_pose[1]
    for dx in (6.0, 10.0):
        edge = np.array([[dx, lane_y - 1.75, 0.0], [dx, lane_y + 1.75, 0.0]])
        centre = np.array([[dx, lane_y, 0.0]])
        (u_r, v_r), (u_l, v_l) = project(edge, scene.ego_pose, cam)[0]
        (u_c, v_c) = project(centre, scene.ego_pose, cam)[0][0]
        right_mark = img[round(v_r), round(u_r)]
        left_mark = img[round(v_l), round(u_l)]
        road = img[round(v_c), round(u_c)]
        assert right_mark.min() > road.max() + 40, (dx, right_mark, road)  # white
        assert left_mark[0] > road[0] + 40 and left_mark[2] < left_mark[0] - 40  # yellow: the lane's left edge
        assert road.max() - road.min() < 20  # grey asphalt


def test_a_shared_boundary_is_marked_by_either_lane():
    # Forward lanes: rightmost lane 0 marks its right edge solid, lane 1 its right edge (shared) dashed.
    scene = straight_road_scene(forward=2, backward=0)
    img = render(scene)["front"].astype(int)
    cam = RIG["front"]
    uv, _ = project(np.array([[x, -3.5, 0.0] for x in np.arange(4.0, 14.0, 0.25)]), scene.ego_pose, cam)
    bright = np.array([img[round(v), round(u)].min() for u, v in uv])
    assert (bright > 150).any() and (bright < 120).any()  # dashes and gaps


def test_dashes_follow_the_configured_pattern():
    scene = straight_road_scene(forward=2, backward=0, length=400.0)
    cam = RIG["front"]
    img = render(scene, dash_length=3.0, dash_gap=6.0)["front"].astype(int)
    # The dashed boundary runs 1.75 m to the ego's left; along it, 3 m of every 9 are painted.
    xs = np.arange(3.0, 12.0, 0.05)
    uv, _ = project(np.array([[x, -3.5, 0.0] for x in xs]), scene.ego_pose, cam)
    bright = np.array([img[round(v), round(u)].min() > 150 for u, v in uv])
    assert 0.25 < bright.mean() < 0.42
    painted = (xs + 200.0) % 9.0 < 3.0  # dashes start at the lane's start, x = -200
    assert (bright == painted).mean() > 0.9


def test_a_long_lane_under_and_behind_the_camera_renders_cleanly():
    # A 2 km road: its polygons pass far behind every camera and under the car.
    scene = straight_road_scene(forward=3, backward=3, length=2000.0)
    views = render(scene)
    for name, img in views.items():
        low = img[-40:].reshape(-1, 3).astype(int)
        assert np.abs(low - np.median(low, axis=0)).max(axis=-1).mean() < 40, name  # road, no garbage


def test_clip_near_keeps_the_part_in_front():
    quad = np.array([[-1.0, 0.0, -2.0], [1.0, 0.0, -2.0], [1.0, 0.0, 4.0], [-1.0, 0.0, 4.0]])
    clipped = _clip_near(quad, 0.05)
    assert len(clipped) == 4 and (clipped[:, 2] >= 0.05 - 1e-12).all()
    np.testing.assert_allclose(sorted(clipped[:, 2]), [0.05, 0.05, 4.0, 4.0])
    assert len(_clip_near(quad - [0.0, 0.0, 10.0], 0.05)) == 0


def test_a_box_straddling_the_camera_plane_does_not_fill_the_image():
    # A low car under the front camera, reaching 2.5 m behind it and 2.5 m ahead.
    empty = render(straight_road_scene())
    under = render(straight_road_scene(agents=[vehicle(1.0, -5.25, 0.0, length=5.0, height=1.2)]))
    front = under["front"]
    np.testing.assert_array_equal(front[:100], empty["front"][:100])  # the sky is still sky
    changed = np.abs(front.astype(int) - empty["front"]).max(axis=-1) > 12
    assert 0.05 < changed.mean() < 0.6  # its roof ahead, in the lower part of the image
    # A tall box around the cameras: seen from inside, every face is a back face; only its
    # shade on the ground shows.
    empty = render(straight_road_scene(), OVERCAST)
    inside = render(straight_road_scene(agents=[vehicle(0.0, -5.25, 0.0, length=8.0, width=3.0, height=3.0)]),
                    OVERCAST)  # fmt: skip
    for name in RIG.names:
        np.testing.assert_array_equal(inside[name][:100], empty[name][:100])
        assert (inside[name].astype(int) <= empty[name].astype(int) + 1).all()


def test_traffic_light_shows_its_state():
    light = (20.0, -3.5, 0.0, 7.0)  # stop line 20 m ahead across both forward lanes
    red = render(straight_road_scene(lights=[(*light, SIGNAL_RED)]))["front"].astype(int)
    green = render(straight_road_scene(lights=[(*light, SIGNAL_GREEN)]))["front"].astype(int)
    diff = np.abs(red - green).max(axis=-1) > 30
    rows, cols = np.nonzero(diff)
    assert len(rows) > 0
    # The lamps sit on a pole right of the stop line, 3-4 m up: above the horizon, right of centre.
    assert rows.max() < 112 and cols.min() > 112
    r, g = red[diff], green[diff]
    assert ((r[:, 0] > 180) & (r[:, 1] < 110)).any()  # a lit red lamp
    assert ((g[:, 1] > 180) & (g[:, 0] < 110)).any()  # a lit green lamp


def test_crosswalk_is_striped():
    corners = np.array([[[12.0, -7.0], [15.0, -7.0], [15.0, 7.0], [12.0, 7.0]]])
    img = render(straight_road_scene(crosswalks=corners))["front"].astype(int)
    cam = RIG["front"]
    uv, _ = project(np.array([[13.5, y, 0.0] for y in np.arange(-6.5, 6.5, 0.1)]), np.array([0.0, -5.25, 0.0]), cam)
    bright = np.array([img[round(v), round(u)].min() > 150 for u, v in uv if 0 <= u < 224])
    changes = np.count_nonzero(np.diff(bright.astype(int)))
    assert changes >= 8  # alternating bars


def test_all_weathers_differ_and_are_deterministic():
    from php_cli.sensors.weather import WEATHERS

    scene = crossroads_scene(0)
    images = {name: render(scene, w, seed=3)["front"] for name, w in WEATHERS.items()}
    names = list(images)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert np.abs(images[a].astype(int) - images[b]).mean() > 2.0, (a, b)
    for name in ("ClearNoon", "HardRainNoon", "ClearNight"):
        again = render(scene, get_weather(name), seed=3)["front"]
        assert again.tobytes() == images[name].tobytes()
    other = render(scene, get_weather("MidRainNoon"), seed=4)["front"]
    assert other.tobytes() != images["MidRainNoon"].tobytes()


def test_night_is_dark_but_lamps_glow():
    scene = straight_road_scene(agents=[vehicle(25.0, 1.75, np.pi)], lights=[(20.0, -3.5, 0.0, 7.0, SIGNAL_RED)])
    night = render(scene, get_weather("ClearNight"))["front"].astype(int)
    noon = render(scene, get_weather("ClearNoon"))["front"].astype(int)
    assert night[:100].mean() < 0.3 * noon[:100].mean()  # dark sky
    assert night.max(axis=-1).max() > 200  # headlights and the red lamp
    # The ego's headlights light the road just ahead more than the road at the sides.
    assert night[180, 112].mean() > night[180, 5].mean()


def test_compose_views_tiles_in_order():
    views = render(straight_road_scene())
    tiled = compose_views(views)
    assert tiled.shape == (224, 4 * 224 + 3 * 4, 3) and tiled.dtype == np.uint8
    np.testing.assert_array_equal(tiled[60:, 228 : 228 + 224], views["left"][60:])


def test_empty_scene_renders():
    from php_cli.world.scene import AgentSet, LaneSet, LightSet, SceneState

    scene = SceneState(np.zeros(3), 0.0, np.array([4.8, 2.0]), -1, LaneSet.empty(), AgentSet.empty(), LightSet.empty())
    views = render(scene)
    assert all(v.shape == (224, 224, 3) for v in views.values())


def ego_to_world(scene, points) -> np.ndarray:
    """Ego-frame points (x forward, y left, z up) [m] as world points (N, 3)."""
    x, y, h = scene.ego_pose
    c, s = np.cos(h), np.sin(h)
    return np.array([[x + c * a - s * b, y + s * a + c * b, z] for a, b, z in points])


@pytest.mark.parametrize("weather", ["ClearNoon", "ClearNight"])
def test_crossroads_sky_road_grass_and_a_car_where_the_camera_model_puts_them(weather):
    scene = crossroads_scene(1)  # the ego on the right lane of the south arm, 32 m before the centre
    w = replace(get_weather(weather), noise_sigma=0.0)
    views = render(scene, w)
    empty = render(replace(scene, agents=AgentSet.empty()), w)
    # The horizon: a 224 px wide, 90 degree camera has f = 112 px; tilted 0.1 rad down, the horizon
    # lies f tan(0.1) = 11.2 px above the centre row 111.5: row 100.3. The back camera looks down
    # the empty arm behind the ego: sky above that row; from row 108 (0.1 - atan(3.5 / 112) = 0.069 rad
    # down, ground 1.6 / tan(0.069) = 23 m away, nearer than the 36 m where haze begins) clear ground.
    back = views["back"].astype(int)
    sky, ground = back[:98], back[108:140]
    assert (sky.std(axis=1).max(axis=-1) < 4).all()  # the sky: one colour per row
    brightness = sky.mean(axis=(1, 2))
    assert (np.diff(brightness) >= -0.5).all() and brightness[-1] > brightness[0] + 5  # brighter towards the horizon
    # Ground, not sky (white paint aside): each row's median far less blue than the sky at the horizon.
    assert (np.median(ground[..., 2], axis=1) < sky[-1, :, 2].min() - 10).all()
    # A point of the ego's lane 6 m ahead is asphalt; 14 m ahead and 6 m right (beyond the road edge at
    # 1.75 m right) is grass.
    cam = RIG["front"]
    (road_uv, grass_uv), _ = project(ego_to_world(scene, [(6.0, 0.0, 0.0), (14.0, -6.0, 0.0)]), scene.ego_pose, cam)
    np.testing.assert_allclose(road_uv, [111.5, 111.5 + 112 * np.tan(np.arctan(1.6 / 5.0) - 0.1)], atol=0.01)
    road = views["front"][round(road_uv[1]), round(road_uv[0])].astype(int)
    grass = views["front"][round(grass_uv[1]), round(grass_uv[0])].astype(int)
    if weather == "ClearNoon":
        assert road.max() - road.min() < 12 and 60 < road.mean() < 160, road  # grey
        assert grass[1] > grass[0] + 8 and grass[1] > grass[2] + 20, grass  # green
    else:
        assert road.mean() > grass.mean() + 20, (road, grass)  # the headlights light the lane ahead
    # The car waiting at the red light on the lane to the left (13.5 m ahead, 3.5 m left, 4.4 m long):
    # the inside of its rear face (1.9 m wide, 0.2 to 1.0 m up) shows the car, not the road.
    rear = ego_to_world(scene, [(11.3, 3.5 - 0.95, 0.2), (11.3, 3.5 + 0.95, 0.2), (11.3, 3.5, 1.0)])
    uv, _ = project(rear, scene.ego_pose, cam)
    (u1, v_bottom), (u0, _), (_, v_top) = uv
    inside = (slice(int(v_top) + 2, int(v_bottom) - 1), slice(int(u0) + 2, int(u1) - 1))
    assert 20 < (u1 - u0) < 25 and 6 < (v_bottom - v_top) < 10  # f x 1.9 m / 9.8 m deep: 22 px
    diff = np.abs(views["front"][inside].astype(int) - empty["front"][inside]).max(axis=-1)
    assert (diff > 12).mean() > (0.99 if weather == "ClearNoon" else 0.6)  # at night: its tail lights and edges


def test_degenerate_lanes_are_skipped():
    from php_cli.world.scene import LaneSet

    good = straight_road_scene(forward=1, backward=0)
    lanes = good.lanes
    one = lanes.centre[:1]
    # A lane of one point first, the good lane, then an empty lane last.
    bad = LaneSet(
        ids=np.array([7, 0, 8], np.int32),
        offsets=np.array([0, 1, 1 + len(lanes.centre), 1 + len(lanes.centre)], np.int32),
        centre=np.concatenate([one, lanes.centre]),
        left=np.concatenate([one, lanes.left]),
        right=np.concatenate([one, lanes.right]),
        width=np.full(3, 3.5, np.float32),
        junction=np.zeros(3, bool),
        speed_limit=np.full(3, 13.9, np.float32),
        line_right=np.full(3, LineType.CONTINUOUS_LINE, np.int8),
        line_left=np.full(3, LineType.CONTINUOUS_LINE, np.int8),
    )
    views = render(replace(good, lanes=bad))
    np.testing.assert_array_equal(views["front"], render(good)["front"])


def test_caches_do_not_change_the_images():
    from php_cli.sensors import boxes, ground

    scenes = [crossroads_scene(2, ego_distance=d) for d in (40.0, 33.0, 40.0)]
    warm = [render(s, get_weather("WetSunset"))["front"] for s in scenes]
    for cache in (ground._LANE_SHAPES, ground._ASSEMBLED, ground._PAINT, ground._FAR, boxes._LIGHT_GEOMETRY):
        cache.clear()
    cold = render(scenes[2], get_weather("WetSunset"))["front"]
    np.testing.assert_array_equal(warm[0], warm[2])
    np.testing.assert_array_equal(warm[0], cold)


def test_opencv_threads_sets_and_restores_the_pool():
    import cv2

    from php_cli.sensors.render import opencv_threads

    before = cv2.getNumThreads()
    with opencv_threads(1):
        assert cv2.getNumThreads() == 1
    assert cv2.getNumThreads() == before


@pytest.mark.parametrize("weather", ["WetSunset", "ClearNight"])
def test_each_camera_renders_as_it_would_alone(weather):
    # The rig's cameras cull, project and order their quads together: no camera may see another's.
    w = replace(get_weather(weather), noise_sigma=0.0, rain=0.0)
    scene = crossroads_scene(3, ego_distance=12.0)
    together = render(scene, w)
    for cam in RIG:
        alone = render_views(scene, CameraRig((cam,)), w, np.random.default_rng(0))
        np.testing.assert_array_equal(alone[cam.name], together[cam.name])


def test_a_lanes_shapes_do_not_depend_on_the_lanes_built_with_it():
    # Lane shapes are cached per lane and built in batches of the lanes a frame lacks: were a
    # lane's vertices, dashes or puddles to depend on its batch, images would depend on the
    # frames rendered before (another --workers split, a resumed run).
    from php_cli.sensors import ground

    lanes = crossroads_scene(4).lanes
    config = RenderConfig()
    ground._LANE_SHAPES.clear()
    all_at_once = ground.lane_shapes(lanes, config)
    assert sum(len(s.puddles) for s in all_at_once) > 10 and sum(len(s.dashes) for s in all_at_once) > 10
    for i in range(len(lanes)):
        a, b = int(lanes.offsets[i]), int(lanes.offsets[i + 1])
        one = replace(lanes, ids=lanes.ids[i : i + 1], offsets=np.array([0, b - a], np.int32),
                      **{f: getattr(lanes, f)[a:b] for f in ("centre", "left", "right")},
                      **{f: getattr(lanes, f)[i : i + 1] for f in ("width", "junction", "speed_limit", "line_right",
                                                                    "line_left")})  # fmt: skip
        ground._LANE_SHAPES.clear()
        alone, together = ground.lane_shapes(one, config)[0], all_at_once[i]
        for field in ("road", "dashes", "puddles", "white", "yellow"):
            np.testing.assert_array_equal(getattr(alone, field), getattr(together, field), err_msg=f"lane {i} {field}")


def test_the_lane_cache_clears_without_losing_a_calls_lanes(monkeypatch):
    # The cache is cleared when it grows past its size; lanes of the call that were cached
    # before the clear must be built again, not looked up (a long php gen-data run over fresh
    # generated towns ended in a KeyError here).
    from php_cli.sensors import ground

    lanes = crossroads_scene(4).lanes
    config = RenderConfig()
    ground._LANE_SHAPES.clear()
    first = ground.lane_shapes(replace(lanes, ids=lanes.ids + 1000), config)  # other keys: fill the cache
    monkeypatch.setattr(ground, "_LANE_CACHE_SIZE", len(first) - 1)
    cached = ground.lane_shapes(lanes, config)  # over the size: clears, then builds these
    moved = replace(lanes, centre=lanes.centre.copy())
    moved.centre[0] += 0.25  # lane 0 changed (a new key); the others are cached
    again = ground.lane_shapes(moved, config)  # over the size again: clears while most keys were hits
    assert len(again) == len(cached)
    for a, b in zip(again[1:], cached[1:], strict=True):
        np.testing.assert_array_equal(a.road, b.road)
