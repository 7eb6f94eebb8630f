"""Property-based tests of the map parsers: text maps, map_server YAML files and their images,
OccupancyGrid data. Whatever the input (random sizes, values, resolutions, origins; truncated or
garbage files), a parser gives a valid grid or a MapError that names the problem: never another
exception. Hypothesis's `ci` profile (test/conftest.py) keeps them within the suite's budget;
`--hypothesis-profile long` runs them longer."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings, strategies as st
from PIL import Image

from eg_ros.core.gridmap import KNOWN_CHARACTERS, WALL, GridMap, MapError, parse_map
from eg_ros.core.map_loader import load_map
from eg_ros.core.ros_map import grid_of_occupancy, occupancy_of_grid_message

MAP_CHARACTERS = sorted(KNOWN_CHARACTERS) + [" ", "x", ";", "\t", "é"]
FILE_SETTINGS = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])


def check_grid(grid: GridMap, max_free_cells: int) -> None:
    """What every parsed grid must be: states the free cells row by row, inside a wall border,
    at most max_free_cells of them, with a start that is free."""
    assert 1 <= grid.n_states <= max_free_cells
    assert len(set(map(tuple, grid.cells.tolist()))) == grid.n_states
    for s, (x, y) in enumerate(grid.cells):
        assert 0 < x < grid.width - 1 and 0 < y < grid.height - 1
        assert grid.rows[y][x] != WALL and grid.state_of(int(x), int(y)) == s
    order = [(int(y), int(x)) for x, y in grid.cells]
    assert order == sorted(order)
    assert not grid.lava.all()
    assert grid.start is None or not grid.lava[grid.start]
    assert all(len(row) == grid.width for row in grid.rows)


def parses_or_names_the_problem(parse, max_free_cells: int):
    """The grid ``parse()`` gives (checked), or None after a MapError with a message."""
    try:
        grid = parse()
    except MapError as error:
        assert str(error)
        return None
    check_grid(grid, max_free_cells)
    return grid


@given(
    rows=st.lists(st.text(alphabet=MAP_CHARACTERS, max_size=12), max_size=10),
    max_free_cells=st.integers(1, 200),
)
def test_any_text_is_a_valid_grid_or_a_map_error(rows, max_free_cells):
    text = "\n".join(rows)
    parses_or_names_the_problem(lambda: parse_map(text, "random", max_free_cells), max_free_cells)


@given(
    width=st.integers(3, 12),
    height=st.integers(3, 12),
    interior=st.data(),
)
def test_an_enclosed_map_parses_to_exactly_its_free_cells(width, height, interior):
    cells = interior.draw(
        st.lists(
            st.sampled_from([".", "#", "L"]), min_size=(width - 2) * (height - 2),
            max_size=(width - 2) * (height - 2),
        )
    )
    assume("." in cells)
    inner = ["".join(cells[r * (width - 2):(r + 1) * (width - 2)]) for r in range(height - 2)]
    text = "\n".join(["#" * width] + [f"#{row}#" for row in inner] + ["#" * width])
    grid = parse_map(text, "enclosed", max_free_cells=10_000)
    check_grid(grid, 10_000)
    assert grid.n_states == sum(c != "#" for c in cells)
    assert int(grid.lava.sum()) == cells.count("L")


@FILE_SETTINGS
@given(content=st.binary(max_size=300))
def test_any_bytes_as_a_text_map_file_are_a_grid_or_a_map_error(tmp_path, content):
    path = tmp_path / "garbage.txt"
    path.write_bytes(content)
    parses_or_names_the_problem(lambda: load_map(str(path), max_free_cells=500), 500)


def image_bytes(pixels: np.ndarray, kind: str) -> bytes:
    """``pixels`` (H, W) uint8 as a PGM or PNG file, or a PNG with an alpha channel."""
    buffer = io.BytesIO()
    if kind == "png-alpha":
        alpha = np.where(pixels % 7 == 0, 128, 255).astype(np.uint8)
        Image.fromarray(np.stack([pixels, alpha], axis=2), "LA").save(buffer, "PNG")
    else:
        Image.fromarray(pixels, "L").save(buffer, "PPM" if kind == "pgm" else "PNG")
    return buffer.getvalue()


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.text(max_size=5),
    st.none(),
)
yaml_keys = st.fixed_dictionaries(
    {},
    optional={
        "resolution": st.one_of(st.floats(0.01, 0.5), numbers),
        "origin": st.one_of(
            st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3),
            st.lists(numbers, max_size=4),
            numbers,
        ),
        "negate": st.one_of(st.sampled_from([0, 1]), numbers),
        "occupied_thresh": st.one_of(st.floats(0, 1), numbers),
        "free_thresh": st.one_of(st.floats(0, 1), numbers),
        "mode": st.one_of(st.sampled_from(["trinary", "scale", "raw"]), st.text(max_size=6)),
        "extra": numbers,
    },
)


@FILE_SETTINGS
@given(
    keys=yaml_keys,
    with_image=st.booleans(),
    pixels=st.integers(1, 40).flatmap(
        lambda w: st.lists(
            st.lists(st.sampled_from([0, 100, 205, 254, 255]), min_size=w, max_size=w),
            min_size=1,
            max_size=40,
        )
    ),
    kind=st.sampled_from(["pgm", "png", "png-alpha", "truncated", "garbage"]),
    cell_size=st.sampled_from([0.05, 0.1, 0.25, 0.5, 0.07, 1e-9, 1e9]),
    max_free_cells=st.integers(1, 2_000),
)
def test_any_map_server_yaml_and_image_are_a_grid_or_a_map_error(
    tmp_path, keys, with_image, pixels, kind, cell_size, max_free_cells
):
    picture = image_bytes(np.array(pixels, dtype=np.uint8), "pgm" if kind == "truncated" else kind)
    if kind == "truncated":
        picture = picture[: max(1, len(picture) // 2)]
    elif kind == "garbage":
        picture = bytes(range(256))[: len(pixels) * 3]
    (tmp_path / "map.img").write_bytes(picture)
    document = {**keys, **({"image": "map.img"} if with_image else {})}
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump(document))
    grid = parses_or_names_the_problem(
        lambda: load_map(str(path), cell_size=cell_size, max_free_cells=max_free_cells),
        max_free_cells,
    )
    if grid is not None:
        # A map that parsed had every key it needs, valid.
        assert {"image", "resolution", "origin"} <= set(document)
        assert grid.resolution == cell_size and all(math.isfinite(v) for v in grid.origin)


@FILE_SETTINGS
@given(content=st.binary(max_size=400), text=st.text(max_size=200))
def test_garbage_yaml_files_are_a_map_error(tmp_path, content, text):
    for payload in (content, text.encode()):
        path = tmp_path / "map.yaml"
        path.write_bytes(payload)
        parses_or_names_the_problem(lambda: load_map(str(path), 0.5, 1_000), 1_000)


def test_a_decompression_bomb_is_refused_with_the_reason(tmp_path):
    # A PGM whose header claims 2e9 pixels: Pillow refuses it before decoding it.
    (tmp_path / "bomb.pgm").write_bytes(b"P5\n50000 40000\n255\n" + bytes(100))
    path = tmp_path / "bomb.yaml"
    path.write_text("image: bomb.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="cannot be read"):
        load_map(str(path), 0.5, 1_000)


@given(
    width=st.integers(0, 30),
    height=st.integers(0, 30),
    extra=st.integers(-3, 3),
    values=st.data(),
    resolution=st.one_of(st.floats(0.01, 1.0), st.floats(allow_nan=True), st.just(0.0)),
    origin=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-7, 7)),
    cell_size=st.sampled_from([0.05, 0.1, 0.5, 1.0]),
    thresholds=st.tuples(st.floats(0, 1), st.floats(0, 1)),
)
def test_any_occupancy_grid_is_a_grid_or_a_map_error(
    width, height, extra, values, resolution, origin, cell_size, thresholds
):
    size = max(0, width * height + extra)
    data = values.draw(st.lists(st.integers(-128, 127), min_size=size, max_size=size))
    free, occupied = sorted(thresholds)
    assume(free < occupied)

    def parse():
        cells = np.asarray(data, dtype=np.int8)
        return grid_of_occupancy(
            occupancy_of_grid_message(cells, occupied, free, width, height),
            resolution,
            origin,
            cell_size,
            "random grid",
            10_000,
        )

    parses_or_names_the_problem(parse, 10_000)


@given(
    width=st.integers(3, 15),
    height=st.integers(3, 15),
    values=st.data(),
    resolution=st.floats(0.01, 2.0),
    origin=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-3.1, 3.1)),
)
def test_the_map_topic_gives_the_other_nodes_the_same_states(
    width, height, values, resolution, origin
):
    from eg_ros.nodes.messages import grid_message, grid_of_message  # needs the ROS messages

    inner = values.draw(
        st.lists(
            st.sampled_from(".#L"), min_size=(width - 2) * (height - 2),
            max_size=(width - 2) * (height - 2),
        )
    )
    assume("." in inner)
    rows = ["".join(inner[r * (width - 2):(r + 1) * (width - 2)]) for r in range(height - 2)]
    text = "\n".join(["#" * width] + [f"#{row}#" for row in rows] + ["#" * width])
    grid = parse_map(text, "sent", 10_000).placed(resolution, origin)
    stamp = __import__("builtin_interfaces.msg", fromlist=["Time"]).Time()
    received = grid_of_message(grid_message(grid, None, stamp), "received")
    assert np.array_equal(received.cells, grid.cells) and np.array_equal(received.lava, grid.lava)
    assert received.resolution == pytest.approx(resolution)
    assert received.origin == pytest.approx(origin, abs=1e-9)


@pytest.mark.parametrize("shape", [(0, 5), (5, 0), (3, 4)])
def test_occupancy_data_of_the_wrong_length_names_both_sizes(shape):
    width, height = shape
    with pytest.raises(MapError, match=r"holds 7 cells, but width x height is"):
        occupancy_of_grid_message(np.zeros(7, dtype=np.int8), 0.65, 0.196, width, height)


def test_text_and_files_agree(tmp_path):
    # The same map read from text and from a file is the same grid.
    text = "#####\n#.S.#\n#.L.#\n#####\n"
    path = Path(tmp_path) / "room.txt"
    path.write_text(text)
    a, b = parse_map(text, "room"), load_map(str(path))
    assert np.array_equal(a.cells, b.cells) and a.start == b.start
