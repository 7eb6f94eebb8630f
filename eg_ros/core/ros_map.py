"""Worlds from ROS maps: ``map_server`` YAML + image files, and OccupancyGrid data.

A map's pixels are read as ``map_server`` reads them (nav2_map_server's map_io): ``shade`` is the
mean of the colour channels in [0, 1], ``occ = shade`` if ``negate`` else ``1 - shade``, and

- ``trinary``: occupied if ``occ > occupied_thresh``, free if ``occ < free_thresh``, else unknown;
- ``scale``: unknown unless fully opaque, then occupied / free as trinary, else 1..99 between;
- ``raw``: the value ``round(255 shade)`` itself, unknown above 100.

Free pixels are those the map would publish as 0. Pixels are grouped into square cells of
``cell_size`` metres from the map's lower-left corner (its ``origin``); a cell is free only if
every pixel in it is free, so unknown pixels count as walls, and pixels left over at the top and
right edge are dropped. The grid then gets a border of walls, so its origin lies one cell below
and left of the map's: every cell covers exactly its pixels when drawn in the ``map`` frame."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from .gridmap import WALL, FREE, GridMap, MapError, parse_map

MODES = ("trinary", "scale", "raw")
#: The most pixels a map image may have: each is held as four float64 shades while it is read, so
#: the largest map takes about a GiB (a 5,792 pixel square: 290 m at 5 cm a pixel).
MAX_MAP_PIXELS = 1 << 25
#: Optional keys of a map YAML file and their defaults: free_thresh 0.196 leaves map_saver's
#: unknown shade (205) unknown.
OPTIONAL_KEYS = {"negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
REQUIRED_KEYS = ("image", "resolution", "origin")


def _number(path: Path, key: str, value, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError(f"map '{path}' key '{key}': {value!r} is not a number")
    if not low <= value <= high:
        raise MapError(f"map '{path}' key '{key}': {value} must lie in [{low:g}, {high:g}]")
    return float(value)


#: The largest text map or YAML file read: a map of max_free_cells cells is far smaller.
MAX_MAP_FILE_BYTES = 64 << 20


def read_text(path: Path, what: str, error: type[ValueError]) -> str:
    """The UTF-8 text of a map or parameter file; ``error`` naming ``what`` if it cannot be
    read, is larger than MAX_MAP_FILE_BYTES or is not text."""
    try:
        size = path.stat().st_size
        if size > MAX_MAP_FILE_BYTES:
            raise error(
                f"{what} has {size} bytes, more than the {MAX_MAP_FILE_BYTES} a map or parameter"
                " file may have"
            )
        return path.read_text(encoding="utf-8")
    except OSError as failure:
        raise error(f"{what} cannot be read: {failure.strerror}") from None
    except UnicodeDecodeError as failure:
        raise error(f"{what} is not UTF-8 text (byte {failure.start}): {failure.reason}") from None


def read_yaml(path: Path, what: str, error: type[ValueError]):
    """The YAML document of a file (see read_text); ``error`` naming ``what`` if it is not YAML."""
    text = read_text(path, what, error)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as failure:
        raise error(f"{what} is not valid YAML: {failure}") from None
    except RecursionError:
        raise error(f"{what} nests deeper than a YAML file of this kind can") from None


def read_map_yaml(path: Path) -> dict:
    """The keys of a map_server YAML file, checked; MapError naming the file and the key."""
    document = read_yaml(path, f"map '{path}'", MapError)
    if not isinstance(document, dict):
        raise MapError(f"map '{path}' must be a YAML mapping with the keys {REQUIRED_KEYS}")
    for key in REQUIRED_KEYS:
        if key not in document:
            raise MapError(
                f"map '{path}' has no key '{key}'; a map_server YAML needs {REQUIRED_KEYS}"
            )
    keys = {**OPTIONAL_KEYS, **document}
    if keys["mode"] not in MODES:
        raise MapError(
            f"map '{path}' key 'mode': unknown mode {keys['mode']!r}; use one of {MODES}"
        )
    if keys["negate"] not in (0, 1, True, False):
        raise MapError(f"map '{path}' key 'negate': {keys['negate']!r} must be 0 or 1")
    keys["negate"] = bool(keys["negate"])
    resolution = keys["resolution"]
    _number(path, "resolution", resolution, 0.0, math.inf)
    if not resolution > 0:
        raise MapError(f"map '{path}' key 'resolution': {resolution} must be > 0 metres per pixel")
    keys["resolution"] = float(resolution)
    for key in ("occupied_thresh", "free_thresh"):
        keys[key] = _number(path, key, keys[key], 0.0, 1.0)
    if not keys["free_thresh"] < keys["occupied_thresh"]:
        raise MapError(
            f"map '{path}' keys 'free_thresh' ({keys['free_thresh']}) and 'occupied_thresh'"
            f" ({keys['occupied_thresh']}): free_thresh must be below occupied_thresh"
        )
    origin = keys["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"map '{path}' key 'origin': {origin!r} must be [x, y, yaw]")
    keys["origin"] = tuple(_number(path, "origin", v, -math.inf, math.inf) for v in origin)
    image = Path(str(keys["image"]))
    keys["image"] = image if image.is_absolute() else path.parent / image
    try:
        found = keys["image"].is_file()
    except (OSError, ValueError):  # a name the file system cannot hold (a NUL, too long)
        found = False
    if not found:
        raise MapError(f"map '{path}' key 'image': no image file '{keys['image']}'")
    return keys


def occupancy_of_image(image_path: Path, mode: str, negate: bool, occupied: float, free: float):
    """(H, W) int8 occupancy as map_server publishes it (-1 unknown, 0 free, 100 occupied), row 0
    the image's top row."""
    from PIL import Image  # only where a map file is read

    try:
        with Image.open(image_path) as image:
            # The header gives the size: a map too large is refused before it is decoded.
            width, height = image.size
            if width * height > MAX_MAP_PIXELS:
                raise MapError(
                    f"image '{image_path}' has {width} x {height} pixels, more than the"
                    f" {MAX_MAP_PIXELS} a map may have; scale it down (e.g. a coarser"
                    " resolution)"
                )
            has_alpha = image.mode in ("LA", "RGBA", "PA") or "transparency" in image.info
            rgba = np.asarray(image.convert("RGBA"), dtype=float) / 255.0
    except MapError:
        raise
    # Pillow's own refusals (not an image, truncated, a decompression bomb, a mode it cannot
    # convert) have no common base class beyond Exception.
    except Exception as error:  # noqa: BLE001
        raise MapError(f"image '{image_path}' cannot be read as a PGM or PNG: {error}") from None
    # Grey images too: map_server averages red, green and blue, which are equal there.
    colours = rgba[:, :, :3]
    alpha = rgba[:, :, 3]
    if mode == "trinary" and has_alpha:
        # map_server averages the alpha (1 opaque) in with the colours in this mode.
        colours = np.concatenate([colours, alpha[:, :, None]], axis=2)
    shade = colours.mean(axis=2)
    occ = shade if negate else 1.0 - shade
    cells = np.full(shade.shape, -1, dtype=np.int8)
    if mode == "raw":
        value = np.round(shade * 255.0)
        known = value <= 100
        cells[known] = value[known].astype(np.int8)
        return cells
    cells[occ > occupied] = 100
    cells[occ < free] = 0
    if mode == "scale":
        between = (occ >= free) & (occ <= occupied)
        cells[between] = np.rint((occ[between] - free) / (occupied - free) * 100.0)
        cells[alpha < 1.0] = -1
    return cells


def cell_pixels(cell_size: float, resolution: float, where: str) -> int:
    """Pixels per cell side; MapError unless ``cell_size`` is a whole number of pixels."""
    pixels = cell_size / resolution
    if pixels < 1.0 - 1e-9:
        raise MapError(
            f"{where}: cell_size {cell_size} m is below the map's resolution {resolution} m;"
            " give a cell_size of at least one pixel"
        )
    if abs(pixels - round(pixels)) > 1e-6:
        raise MapError(
            f"{where}: cell_size {cell_size} m is not a whole number of {resolution} m pixels;"
            f" use a multiple of {resolution}, e.g. {round(pixels) * resolution:g}"
        )
    return int(round(pixels))


def grid_of_occupancy(
    occupancy: np.ndarray,
    resolution: float,
    origin: tuple[float, float, float],
    cell_size: float,
    name: str,
    max_free_cells: int,
    image: str | None = None,
) -> GridMap:
    """A GridMap of (H, W) occupancy values, row 0 the top: cells of ``cell_size`` metres, free
    where every pixel is 0, with a wall border; the grid keeps the map's metric frame."""
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapError(f"map '{name}': resolution {resolution} must be a number > 0 (m a pixel)")
    if not all(math.isfinite(v) for v in origin):
        raise MapError(f"map '{name}': origin {tuple(origin)} must be finite (x, y, yaw)")
    pixels = cell_pixels(cell_size, resolution, f"map '{name}'")
    height, width = occupancy.shape
    rows, columns = height // pixels, width // pixels
    if rows == 0 or columns == 0:
        raise MapError(
            f"map '{name}' key 'cell_size': the map ({width} x {height} pixels) is smaller than"
            f" one cell of {pixels} x {pixels} pixels; use a smaller cell_size"
        )
    # Bottom-aligned: the origin is the lower-left corner of the map, and of the cells.
    first_row = height - rows * pixels
    block = occupancy[first_row:, : columns * pixels] == 0
    free = block.reshape(rows, pixels, columns, pixels).all(axis=(1, 3))
    n_free = int(free.sum())
    if n_free == 0:
        raise MapError(
            f"map '{name}' has no free cell of {cell_size} m (a cell is free only if all of its"
            " pixels are); check the thresholds and negate, or use a smaller cell_size"
        )
    if n_free > max_free_cells:
        raise MapError(
            f"map '{name}' has {n_free} free cells of {cell_size} m, more than max_free_cells ="
            f" {max_free_cells}; raise max_free_cells or use a larger cell_size"
        )
    text = np.full((rows + 2, columns + 2), WALL)
    text[1:-1, 1:-1] = np.where(free, FREE, WALL)
    grid = parse_map("\n".join("".join(row) for row in text), name, max_free_cells)
    x, y, yaw = origin
    # The border puts the grid's lower-left corner one cell down and left, along the map's axes.
    dx, dy = -cell_size * (math.cos(yaw) - math.sin(yaw)), -cell_size * (
        math.sin(yaw) + math.cos(yaw)
    )
    extent = (x, x + width * resolution, y, y + height * resolution)
    return grid.placed(cell_size, (x + dx, y + dy, yaw), image, extent if image else None)


def load_ros_map(path: str | Path, cell_size: float, max_free_cells: int) -> GridMap:
    """A GridMap of a map_server YAML file and its PGM or PNG image; MapError naming the file and
    the key of any problem."""
    path = Path(path)
    keys = read_map_yaml(path)
    occupancy = occupancy_of_image(
        keys["image"], keys["mode"], keys["negate"], keys["occupied_thresh"], keys["free_thresh"]
    )
    return grid_of_occupancy(
        occupancy,
        keys["resolution"],
        keys["origin"],
        cell_size,
        str(path),
        max_free_cells,
        str(keys["image"]),
    )


def occupancy_of_grid_message(
    data: np.ndarray, occupied: float, free: float, width: int, height: int
) -> np.ndarray:
    """(H, W) int8 occupancy of an OccupancyGrid's (W H,) data (row 0 its bottom row) thresholded
    like a map file, row 0 the top: free (0) below ``free``, occupied above ``occupied``.
    MapError unless the data holds width x height cells."""
    if len(data) != width * height:
        raise MapError(
            f"the grid's data holds {len(data)} cells, but width x height is {width} x"
            f" {height} = {width * height}; publish row-major data of that many cells"
        )
    values = np.asarray(data).reshape(height, width)
    probability = values.astype(float) / 100.0
    cells = np.full(values.shape, -1, dtype=np.int8)
    known = values >= 0
    cells[known & (probability > occupied)] = 100
    cells[known & (probability < free)] = 0
    return np.flipud(cells)
