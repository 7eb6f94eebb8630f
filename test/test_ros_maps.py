"""Worlds from map_server YAML + image files: pixels, cells, frames and every refusal."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from eg_ros.core.gridmap import MapError
from eg_ros.core.map_loader import load_map
from eg_ros.core.ros_map import grid_of_occupancy, occupancy_of_grid_message
from eg_ros.core.world import GridWorld

FREE, OCCUPIED, UNKNOWN = 254, 0, 205  # the shades map_saver writes


def write_pgm(path: Path, pixels: np.ndarray, comment: str | None = None) -> None:
    """A binary (P5) PGM, with a comment line in its header if given, as map_saver writes."""
    height, width = pixels.shape
    header = "P5\n" + (f"# {comment}\n" if comment else "") + f"{width} {height}\n255\n"
    path.write_bytes(header.encode() + pixels.astype(np.uint8).tobytes())


def write_yaml(folder: Path, image: str, **keys) -> Path:
    values = {
        "image": image,
        "resolution": 0.05,
        "origin": [-1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        **keys,
    }
    lines = [f"{key}: {value}" for key, value in values.items() if value is not None]
    path = folder / "map.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def room_pixels(
    cells_x: int, cells_y: int, pixels: int, walls: list[tuple[int, int]]
) -> np.ndarray:
    """An image of cells_x x cells_y free cells of ``pixels`` pixels, with one dark pixel in each
    of the (x, y) cells of ``walls`` (y from the top)."""
    image = np.full((cells_y * pixels, cells_x * pixels), FREE, dtype=np.uint8)
    for x, y in walls:
        image[y * pixels + pixels // 2, x * pixels + pixels // 3] = OCCUPIED
    return image


def free_cells(grid) -> set[tuple[int, int]]:
    return {(int(x), int(y)) for x, y in grid.cells}


def test_a_pgm_with_a_header_comment_gives_the_free_cells_and_the_frame(tmp_path):
    # 6 x 4 cells of 10 pixels (0.05 m pixels, 0.5 m cells); one dark pixel walls a cell.
    write_pgm(tmp_path / "map.pgm", room_pixels(6, 4, 10, [(2, 1)]), "CREATOR: map_saver.cpp")
    grid = load_map(str(write_yaml(tmp_path, "map.pgm")), cell_size=0.5)
    expected = {(x + 1, y + 1) for x in range(6) for y in range(4)} - {(3, 2)}
    assert free_cells(grid) == expected
    assert (grid.width, grid.height) == (8, 6)  # the border of walls
    assert grid.resolution == 0.5
    # One cell below and left of the map's origin, so each cell lies over its own pixels.
    assert grid.origin == pytest.approx((-1.5, 1.5, 0.0))
    assert grid.image == str(tmp_path / "map.pgm")


def test_negate_swaps_what_is_free(tmp_path):
    pixels = 255 - room_pixels(3, 2, 2, [(0, 0)])  # dark floor, one light pixel
    write_pgm(tmp_path / "map.pgm", pixels)
    grid = load_map(str(write_yaml(tmp_path, "map.pgm", negate=1, resolution=0.25)), cell_size=0.5)
    assert free_cells(grid) == {(x + 1, y + 1) for x in range(3) for y in range(2)} - {(1, 1)}


def test_unknown_pixels_and_leftover_edges_are_not_free(tmp_path):
    pixels = room_pixels(4, 3, 2, [])
    pixels[0, 0] = UNKNOWN  # top-left cell: one unknown pixel
    # One extra column on the right and one extra row on the top: not a whole cell, dropped.
    pixels = np.pad(pixels, ((1, 0), (0, 1)), constant_values=FREE)
    write_pgm(tmp_path / "map.pgm", pixels)
    grid = load_map(str(write_yaml(tmp_path, "map.pgm", resolution=0.25)), cell_size=0.5)
    assert free_cells(grid) == {(x + 1, y + 1) for x in range(4) for y in range(3)} - {(1, 1)}
    assert (grid.width, grid.height) == (6, 5)


@pytest.mark.parametrize(
    "mode, shade, free",
    [
        ("trinary", 230, True),  # occ 0.098 < free_thresh
        ("trinary", 150, False),  # occ 0.41: unknown
        ("scale", 230, True),
        ("scale", 150, False),  # occ 0.41: 46 of 100, not free
        ("raw", 0, True),  # the value itself: 0 free
        ("raw", 40, False),
    ],
)
def test_each_mode_reads_a_pixel_as_map_server_does(tmp_path, mode, shade, free):
    pixels = room_pixels(2, 1, 1, [])
    pixels[:] = 0 if mode == "raw" else FREE
    pixels[0, 1] = shade
    write_pgm(tmp_path / "map.pgm", pixels)
    grid = load_map(str(write_yaml(tmp_path, "map.pgm", mode=mode, resolution=0.5)), cell_size=0.5)
    assert free_cells(grid) == ({(1, 1), (2, 1)} if free else {(1, 1)})


def test_a_png_with_transparency_counts_transparent_pixels_as_unknown(tmp_path):
    rgba = np.zeros((2, 3, 4), dtype=np.uint8)
    rgba[:, :, :3], rgba[:, :, 3] = FREE, 255
    rgba[1, 2, 3] = 0  # bottom-right pixel transparent
    Image.fromarray(rgba, "RGBA").save(tmp_path / "map.png")
    for mode in ("trinary", "scale"):
        path = write_yaml(tmp_path, "map.png", mode=mode, resolution=0.5)
        grid = load_map(str(path), cell_size=0.5)
        assert free_cells(grid) == {(1, 1), (2, 1), (3, 1), (1, 2), (2, 2)}, mode


def test_the_published_map_keeps_the_metric_frame(tmp_path):
    from eg_ros.nodes.messages import cell_centre, grid_message

    write_pgm(tmp_path / "map.pgm", room_pixels(3, 2, 10, [(0, 0)]))
    path = write_yaml(tmp_path, "map.pgm", origin=[4.0, -3.0, 0.0])
    grid = load_map(str(path), cell_size=0.5)
    msg = grid_message(grid, None, __import__("builtin_interfaces.msg").msg.Time())
    assert msg.header.frame_id == "map"
    assert (msg.info.resolution, msg.info.width, msg.info.height) == (0.5, 5, 4)
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (3.5, -3.5)
    assert (msg.info.origin.orientation.z, msg.info.origin.orientation.w) == (0.0, 1.0)
    data = np.array(msg.data).reshape(4, 5)  # row 0 is the bottom
    expected = np.full((4, 5), 100)
    expected[1:3, 1:4] = 0
    expected[2, 1] = 100  # the walled cell: top-left of the map
    assert (data == expected).all()
    # The centre of the bottom-left free cell is 0.25 m inside the map's own corner.
    state = grid.state_of(1, 2)
    assert cell_centre(grid, state) == pytest.approx((4.25, -2.75))


def test_a_rotated_origin_rotates_the_border_shift():
    grid = grid_of_occupancy(
        np.zeros((2, 2), dtype=np.int8), 1.0, (0.0, 0.0, math.pi / 2), 1.0, "rotated", 100
    )
    # The map's axes point up and left: one cell "down and left" of its corner is (+1, -1).
    assert grid.origin[:2] == pytest.approx((1.0, -1.0))


def test_a_live_grid_is_thresholded_like_a_file():
    data = np.array([0, 30, 100, -1, 10, 70], dtype=np.int8)  # row 0 is the bottom
    occupancy = occupancy_of_grid_message(data, 0.65, 0.25, 3, 2)
    assert (occupancy == np.array([[-1, 0, 100], [0, -1, 100]])).all()


def test_a_map_world_explores(tmp_path):
    write_pgm(tmp_path / "map.pgm", room_pixels(5, 4, 10, [(2, 2)]))
    world = GridWorld.from_preset(str(write_yaml(tmp_path, "map.pgm")), seed=3)
    assert world.n_states == 19
    for _ in range(20):
        world.step(int(world.step_count % 5))
    assert 0 <= world.state < 19


@pytest.mark.parametrize(
    "change, message",
    [
        ({"image": "missing.pgm"}, "key 'image': no image file"),
        ({"free_thresh": 0.7}, "free_thresh must be below occupied_thresh"),
        ({"occupied_thresh": 1.5}, "key 'occupied_thresh': 1.5 must lie in \\[0, 1\\]"),
        ({"free_thresh": "low"}, "key 'free_thresh': 'low' is not a number"),
        ({"mode": "fancy"}, "key 'mode': unknown mode 'fancy'"),
        ({"negate": 2}, "key 'negate': 2 must be 0 or 1"),
        ({"resolution": 0}, "key 'resolution': 0 must be > 0"),
        ({"origin": "[1, 2]"}, "key 'origin'"),
        ({"resolution": None}, "has no key 'resolution'"),
    ],
)
def test_bad_map_files_are_refused_naming_the_file_and_key(tmp_path, change, message):
    write_pgm(tmp_path / "map.pgm", room_pixels(2, 2, 10, []))
    path = write_yaml(tmp_path, change.pop("image", "map.pgm"), **change)
    with pytest.raises(MapError, match=message) as refused:
        load_map(str(path))
    assert str(path) in str(refused.value)


def test_maps_without_free_cells_too_fine_cells_or_too_many_cells_are_refused(tmp_path):
    write_pgm(tmp_path / "dark.pgm", np.zeros((20, 20)))
    with pytest.raises(MapError, match="has no free cell"):
        load_map(str(write_yaml(tmp_path, "dark.pgm")))
    write_pgm(tmp_path / "map.pgm", room_pixels(4, 4, 10, []))
    path = write_yaml(tmp_path, "map.pgm")
    with pytest.raises(MapError, match="cell_size 0.01 m is below the map's resolution 0.05"):
        load_map(str(path), cell_size=0.01)
    with pytest.raises(MapError, match="cell_size 0.12 m is not a whole number"):
        load_map(str(path), cell_size=0.12)
    with pytest.raises(MapError, match="16 free cells .* more than max_free_cells = 15"):
        load_map(str(path), max_free_cells=15)
    with pytest.raises(MapError, match="no map file"):
        load_map(str(tmp_path / "absent.yaml"))
    (tmp_path / "text.pgm").write_text("not an image")
    with pytest.raises(MapError, match="cannot be read as a PGM or PNG"):
        load_map(str(write_yaml(tmp_path, "text.pgm")))


def test_the_gridworld_takes_a_live_map_and_the_others_learn_its_geometry():
    """A map_server-like publisher on a latched topic; the gridworld builds its world from it,
    publishes it in the same frame, and the model node learns the same states from that."""
    rclpy = pytest.importorskip("rclpy", reason="run through scripts/run_tests.py")
    from nav_msgs.msg import OccupancyGrid
    from rclpy.parameter import Parameter

    from rclpy.executors import SingleThreadedExecutor

    from eg_ros.nodes.messages import grid_of_message
    from eg_ros.nodes.qos import LATCHED_QOS
    from eg_ros.nodes.gridworld_node import GridworldNode
    from eg_ros.nodes.model_node import ModelNode
    from eg_ros.run.domains import claim_domain_id

    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    nodes = []
    executor = SingleThreadedExecutor(context=context)

    def spin_until(condition, timeout: float = 60.0) -> None:
        # The nodes wait for their maps in the executor: their constructors return at once.
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, "timed out"
            executor.spin_once(timeout_sec=0.1)

    try:
        server = rclpy.create_node("fake_map_server", context=context)
        nodes.append(server)
        live = OccupancyGrid()
        live.header.frame_id = "map"
        live.info.resolution, live.info.width, live.info.height = 0.1, 20, 10
        live.info.origin.position.x, live.info.origin.position.y = 2.0, -1.0
        live.info.origin.orientation.w = 1.0
        data = np.zeros((10, 20), dtype=np.int8)  # row 0 is the bottom
        data[0:5, 0:5] = 100  # bottom-left cell occupied
        data[7, 12] = -1  # one unknown pixel in the top row of cells, third column
        live.data = data.ravel().tolist()
        server.create_publisher(OccupancyGrid, "/live_map", LATCHED_QOS).publish(live)
        gridworld = GridworldNode(
            context=context,
            parameter_overrides=[
                Parameter("map_topic", value="/live_map"),
                Parameter("world", value="no_such_world"),  # unused: the topic wins
            ],
        )
        nodes.append(gridworld)
        executor.add_node(server)
        executor.add_node(gridworld)
        spin_until(lambda: hasattr(gridworld, "grid"))
        # 4 x 2 cells of 0.5 m; (0, bottom) occupied, (2, top) unknown.
        expected = {(x + 1, y + 1) for x in range(4) for y in range(2)} - {(1, 2), (3, 1)}
        assert free_cells(gridworld.grid) == expected
        assert gridworld.grid.origin == pytest.approx((1.5, -1.5, 0.0))
        probe = rclpy.create_node("map_reader", context=context)
        nodes.append(probe)
        received = []
        probe.create_subscription(OccupancyGrid, "map", received.append, LATCHED_QOS)
        executor.add_node(probe)
        spin_until(lambda: received)
        published = received[0]
        assert published.header.frame_id == "map"
        assert (published.info.resolution, published.info.width, published.info.height) == (
            0.5,
            6,
            4,
        )
        assert (published.info.origin.position.x, published.info.origin.position.y) == (1.5, -1.5)
        learnt = grid_of_message(published, "gridworld map")
        assert (learnt.cells == gridworld.grid.cells).all()
        assert (learnt.lava == gridworld.grid.lava).all()
        model = ModelNode(context=context)
        nodes.append(model)
        executor.add_node(model)
        spin_until(lambda: hasattr(model, "model"))
        assert model.model.n_states == gridworld.grid.n_states == 6
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.shutdown(context=context)
        lock.close()
