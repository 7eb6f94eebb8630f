"""Grid maps: parsing the plain-text map format and the built-in maps.

Map format (one character per cell, every row the same length):

    #   wall
    .   free cell
    L   lava (a free cell that is a perfect sink)
    S   free cell where the agent starts (at most one; without it the start is drawn uniformly)

Lines starting with ``;`` are comments; blank lines are ignored. The grid must be enclosed by walls
or the agent could step off it, so the parser pads nothing: a free cell on the border is an error.
Cell coordinates are (x, y) with x the column and y the row counted from the top line; "up" is y -
1. States are the free cells (lava included) numbered row by row, left to right."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from eg_ros.settings import default

WALL, FREE, LAVA, START = "#", ".", "L", "S"
KNOWN_CHARACTERS = {WALL, FREE, LAVA, START}
#: Largest number of free cells the dense forward model takes: it holds |S| x |A| x |S| float64
#: counts, so 4,096 cells already need 640 MiB. The sparse model has no such bound.
MAX_DENSE_STATES = 4096


#: Suffixes of map_server YAML files: such a world is read by :mod:`eg_ros.core.ros_map`.
MAP_SUFFIXES = (".yaml", ".yml")


def is_map_file(name: str) -> bool:
    """Whether ``name`` names a map_server YAML file (by its suffix)."""
    return Path(name).suffix.lower() in MAP_SUFFIXES


class MapError(ValueError):
    """A map text that cannot be used, with the line and column of the problem where known."""


@dataclass(frozen=True)
class GridMap:
    """A parsed map.

    Attributes:
        name: where the map came from (built-in name or file path).
        rows: the map text, one string per row.
        cells: (S, 2) int array of the (x, y) of every state.
        lava: (S,) bool array, True where the state is lava.
        start: state index of the start cell, or None for a uniformly random start.
        resolution: metres per cell (1 for a text map).
        origin: (x, y, yaw) of the grid's lower-left corner in the ``map`` frame (m, m, rad).
        image: the image of a map file the grid came from, or None.
        image_extent: (left, right, bottom, top) of that image in the ``map`` frame (m).
    """

    name: str
    rows: tuple[str, ...]
    cells: np.ndarray
    lava: np.ndarray
    start: int | None
    resolution: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    image: str | None = None
    image_extent: tuple[float, float, float, float] | None = None
    _index: dict[tuple[int, int], int] = field(repr=False, compare=False, default_factory=dict)

    @property
    def width(self) -> int:
        return len(self.rows[0])

    @property
    def height(self) -> int:
        return len(self.rows)

    @property
    def n_states(self) -> int:
        return len(self.cells)

    def state_of(self, x: int, y: int) -> int:
        """State index of cell (x, y); raises KeyError naming the cell if it is a wall or off the
        map."""
        try:
            return self._index[x, y]
        except KeyError:
            raise KeyError(f"cell ({x}, {y}) is not a free cell of map '{self.name}'") from None

    def is_free(self, x: int, y: int) -> bool:
        return (x, y) in self._index

    def placed(
        self,
        resolution: float,
        origin: tuple[float, float, float],
        image: str | None = None,
        image_extent: tuple[float, float, float, float] | None = None,
    ) -> "GridMap":
        """The same grid in a metric frame: cells of ``resolution`` m, lower-left corner at
        ``origin``."""
        return replace(
            self,
            resolution=float(resolution),
            origin=tuple(origin),
            image=image,
            image_extent=image_extent,
        )

    def digest(self) -> str:
        """A hash of the geometry (cells and lava), e.g. to tell whose record a record is."""
        return hashlib.sha256(self.cells.tobytes() + self.lava.tobytes()).hexdigest()[:16]

    def neighbours(self) -> list[np.ndarray]:
        """Per state, the sorted (k,) states of s itself and the free cells next to it: the rows
        of :meth:`neighbourhood` without its (S, S) array."""
        lists = []
        for s, (x, y) in enumerate(self.cells):
            near = [s]
            for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                neighbour = self._index.get((int(x) + dx, int(y) + dy))
                if neighbour is not None:
                    near.append(neighbour)
            lists.append(np.array(sorted(near), dtype=np.int64))
        return lists

    def neighbourhood(self) -> np.ndarray:
        """(S, S) bool: True where s' is s itself or a free cell next to s (left, right, up,
        down)."""
        near = np.eye(self.n_states, dtype=bool)
        for s, (x, y) in enumerate(self.cells):
            for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                neighbour = self._index.get((int(x) + dx, int(y) + dy))
                if neighbour is not None:
                    near[s, neighbour] = True
        return near


def parse_map(text: str, name: str = "<text>", max_free_cells: int | None = None) -> GridMap:
    """Parse a map in the format of this module's docstring; raise MapError naming any problem."""
    rows: list[str] = []
    line_numbers: list[int] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip("\r\n").rstrip()
        if not line or line.lstrip().startswith(";"):
            continue
        rows.append(line)
        line_numbers.append(number)
    if not rows:
        raise MapError(
            f"map '{name}' has no rows: write one line per grid row using"
            f" {sorted(KNOWN_CHARACTERS)}"
        )
    width = len(rows[0])
    for row, number in zip(rows, line_numbers):
        if len(row) != width:
            raise MapError(
                f"map '{name}' line {number}: ragged row of length {len(row)}, expected {width}"
                " like the first row; every row must have the same number of cells"
            )
        for column, ch in enumerate(row):
            if ch not in KNOWN_CHARACTERS:
                raise MapError(
                    f"map '{name}' line {number} column {column + 1}: unknown character {ch!r};"
                    " use '#' wall, '.' free, 'L' lava, 'S' start"
                )
    cells: list[tuple[int, int]] = []
    lava: list[bool] = []
    start: int | None = None
    height = len(rows)
    for y, (row, number) in enumerate(zip(rows, line_numbers)):
        for x, ch in enumerate(row):
            if ch == WALL:
                continue
            if x in (0, width - 1) or y in (0, height - 1):
                raise MapError(
                    f"map '{name}' line {number} column {x + 1}: free cell {ch!r} on the border;"
                    " enclose the map with walls '#'"
                )
            if ch == START:
                if start is not None:
                    raise MapError(
                        f"map '{name}' line {number}: a second start cell 'S'; a map has at"
                        " most one"
                    )
                start = len(cells)
            cells.append((x, y))
            lava.append(ch == LAVA)
    if not cells:
        raise MapError(f"map '{name}' has no free cell: mark at least one cell '.'")
    if all(lava):
        raise MapError(
            f"map '{name}' has only lava cells: mark at least one cell '.' the agent can be"
            " reset to"
        )
    max_free_cells = default("max_free_cells") if max_free_cells is None else max_free_cells
    if len(cells) > max_free_cells:
        raise MapError(
            f"map '{name}' has {len(cells)} free cells, more than max_free_cells ="
            f" {max_free_cells}; raise max_free_cells or use a smaller map"
        )
    return GridMap(
        name=name,
        rows=tuple(rows),
        cells=np.array(cells, dtype=np.int64).reshape(-1, 2),
        lava=np.array(lava, dtype=bool),
        start=start,
        _index={cell: i for i, cell in enumerate(cells)},
    )


def open_room_text(side: int) -> str:
    """The map text of an open room of ``side`` x ``side`` free cells inside its walls."""
    rows = ["#" * (side + 2)] + ["#" + "." * side + "#"] * side + ["#" * (side + 2)]
    return "\n".join(rows) + "\n"


def with_start(grid: GridMap, x: int, y: int) -> GridMap:
    """The same map with its start moved to cell (x, y); MapError if that cell is a wall or
    lava."""
    if not grid.is_free(x, y):
        raise MapError(
            f"start ({x}, {y}) is inside a wall or off map '{grid.name}'; choose a free cell"
        )
    state = grid.state_of(x, y)
    if grid.lava[state]:
        raise MapError(
            f"start ({x}, {y}) is a lava cell of map '{grid.name}'; choose a cell that is not lava"
        )
    return replace(grid, start=state)
