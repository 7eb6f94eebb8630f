"""An office-like floor as a map_server map: 30 m x 15 m at 0.05 m per pixel (600 x 300 pixels).

A corridor runs along the middle; offices of 5 m open off it on both sides through 1.2 m doors, and
one large meeting room fills the east end. Walls are 0.15 m thick, the outside is unknown (205),
the floor free (254), walls occupied (0): the shades nav2's map_saver writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

RESOLUTION = 0.05
WIDTH_M, HEIGHT_M = 30.0, 15.0
FREE, OCCUPIED, UNKNOWN = 254, 0, 205


def office_pixels() -> np.ndarray:
    """(300, 600) uint8 image of the floor, row 0 the north (top) edge."""
    px = lambda metres: int(round(metres / RESOLUTION))  # noqa: E731
    height, width, wall = px(HEIGHT_M), px(WIDTH_M), px(0.15)
    image = np.full((height, width), UNKNOWN, dtype=np.uint8)
    inner = slice(px(0.5), height - px(0.5)), slice(px(0.5), width - px(0.5))
    image[inner] = FREE
    top, bottom = px(0.5), height - px(0.5)
    left, right = px(0.5), width - px(0.5)
    for row in (top, bottom - wall):
        image[row:row + wall, left:right] = OCCUPIED
    for column in (left, right - wall):
        image[top:bottom, column:column + wall] = OCCUPIED
    corridor_north, corridor_south = px(6.5), px(8.5)
    east = px(24.0)  # the meeting room beyond
    for row in (corridor_north, corridor_south):
        image[row:row + wall, left:east] = OCCUPIED
    image[top:bottom, east:east + wall] = OCCUPIED
    door = px(1.2)
    for x in np.arange(5.0, 24.0, 5.0):  # office partitions every 5 m
        image[top:corridor_north, px(x):px(x) + wall] = OCCUPIED
        image[corridor_south:bottom, px(x):px(x) + wall] = OCCUPIED
    for x in np.arange(1.5, 24.0, 5.0):  # a door from each office to the corridor
        image[corridor_north:corridor_north + wall, px(x):px(x) + door] = FREE
        image[corridor_south:corridor_south + wall, px(x):px(x) + door] = FREE
    middle = (corridor_north + corridor_south) // 2
    image[middle - door // 2:middle + door // 2, east:east + wall] = (
        FREE  # the meeting room's door
    )
    return image


def write_office_map(folder: Path) -> Path:
    """Write office.pgm and office.yaml into ``folder``; the YAML's path."""
    folder.mkdir(parents=True, exist_ok=True)
    image = office_pixels()
    height, width = image.shape
    comment = f"# CREATOR: eg_ros bench/office_map.py {RESOLUTION:.3f} m/pix"
    header = f"P5\n{comment}\n{width} {height}\n255\n"
    (folder / "office.pgm").write_bytes(header.encode() + image.tobytes())
    path = folder / "office.yaml"
    path.write_text(
        "image: office.pgm\nmode: trinary\nresolution: 0.05\norigin: [-2.0, -1.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return path
