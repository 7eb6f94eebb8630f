"""Where a map comes from: a built-in map by name, a text map file, or a map_server YAML file
(:mod:`.ros_map`)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from eg_ros.settings import check, default

from .gridmap import GridMap, MapError, is_map_file, parse_map
from .ros_map import load_ros_map, read_text


def builtin_map_names() -> list[str]:
    """Names of the maps shipped in ``eg_ros/core/maps`` (file stem of each ``.txt``)."""
    folder = resources.files("eg_ros.core") / "maps"
    return sorted(
        Path(str(entry)).stem for entry in folder.iterdir() if str(entry).endswith(".txt")
    )


def load_map(
    name_or_path: str,
    cell_size: float | None = None,
    max_free_cells: int | None = None,
) -> GridMap:
    """A built-in map by name, a text map file, or a map_server YAML file (``.yaml``, grouped into
    cells of ``cell_size`` m) by path; MapError naming the choices when none exists."""
    max_free_cells = default("max_free_cells") if max_free_cells is None else max_free_cells
    if name_or_path in builtin_map_names():
        text = (resources.files("eg_ros.core") / "maps" / f"{name_or_path}.txt").read_text()
        return parse_map(text, name=name_or_path, max_free_cells=max_free_cells)
    path = Path(name_or_path)
    if is_map_file(name_or_path):
        if not path.is_file():
            raise MapError(f"no map file '{path}'; give the path of a map_server YAML file")
        cell_size = check("cell_size", default("cell_size") if cell_size is None else cell_size)
        return load_ros_map(path, cell_size, max_free_cells)
    if path.is_file():
        text = read_text(path, f"map '{path}'", MapError)
        return parse_map(text, name=str(path), max_free_cells=max_free_cells)
    raise MapError(
        f"no built-in map or file named '{name_or_path}'; built-in maps:"
        f" {', '.join(builtin_map_names())}, or give the path of a map file (text, or a"
        " map_server .yaml)"
    )
