"""Make the example ROS maps from solid boxes (deterministic, NumPy only).

    python scripts/make_office_map.py                       # jaxnav/configs/maps/office.yaml
    python scripts/make_office_map.py --out OUT.yaml        # the office elsewhere
    python scripts/make_office_map.py --building OUT.yaml   # 20 m x 20 m benchmark map

The office is 10 m x 8 m at 5 cm (200 x 160 cells): four rooms off a 1.2 m corridor,
0.9 m doors, 0.1 m walls and some furniture. The building is 20 m x 20 m at 5 cm
(400 x 400 cells): two corridors crossing, twelve rooms with doors, and furniture.
Every coordinate is a multiple of 5 cm, so the boxes cover whole cells.
"""

from __future__ import annotations

import argparse
import types
from pathlib import Path

import numpy as np

from jaxnav.scenarios.map_file import OccupancyMap, rasterize, save_map

RESOLUTION = 0.05  # m per cell
WALL = 0.1  # m, wall thickness
DOOR = 0.9  # m, door width
OFFICE_PATH = Path(__file__).resolve().parent.parent / "jaxnav" / "configs" / "maps" / "office.yaml"

Box = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax (m)


def wall_x(y: float, x0: float, x1: float, doors: tuple[float, ...] = ()) -> list[Box]:
    """A wall along x at height [y, y + WALL] from x0 to x1, with a DOOR-wide gap starting
    at each x in ``doors``."""
    boxes, x = [], x0
    for d in sorted(doors):
        boxes.append((x, y, d, y + WALL))
        x = d + DOOR
    boxes.append((x, y, x1, y + WALL))
    return [b for b in boxes if b[2] > b[0]]


def wall_y(x: float, y0: float, y1: float, doors: tuple[float, ...] = ()) -> list[Box]:
    """A wall along y at [x, x + WALL] from y0 to y1, with doors starting at each y."""
    return [(b[1], b[0], b[3], b[2]) for b in wall_x(x, y0, y1, doors)]


def outer_walls(w: float, h: float) -> list[Box]:
    return [(0, 0, w, WALL), (0, h - WALL, w, h), (0, 0, WALL, h), (w - WALL, 0, w, h)]


def office_boxes() -> list[Box]:
    """The office's walls and furniture (m)."""
    boxes = outer_walls(10.0, 8.0)
    # Corridor y in [3.4, 4.6]: its walls have one door per room.
    boxes += wall_x(3.3, 0.1, 9.9, doors=(2.0, 7.0))
    boxes += wall_x(4.6, 0.1, 9.9, doors=(1.5, 6.5))
    boxes += wall_y(4.95, 0.1, 3.3)  # between the two lower rooms
    boxes += wall_y(3.95, 4.7, 7.9)  # between the two upper rooms
    boxes += [
        (0.6, 0.6, 1.8, 1.4),  # desks, lower left room
        (3.0, 1.8, 4.2, 2.6),
        (6.0, 0.5, 7.6, 1.3),  # meeting table, lower right
        (9.3, 1.0, 9.9, 2.6),  # shelf against the east wall
        (0.5, 7.3, 2.5, 7.9),  # sofa against the north wall, upper left
        (5.0, 6.0, 6.2, 7.0),  # table, upper right
        (8.5, 5.5, 9.9, 5.9),  # shelf against the east wall
    ]
    return boxes


def building_boxes() -> list[Box]:
    """The 20 m x 20 m building's walls and furniture (m)."""
    boxes = outer_walls(20.0, 20.0)
    # Corridors: x in [9.4, 10.6] (north-south) and y in [9.4, 10.6] (east-west).
    # Spans overlap at the crossing's corners so no diagonal slit is left.
    for lo, hi in ((0.1, 9.4), (10.6, 19.9)):
        boxes += wall_x(9.3, lo, hi, doors=(lo + 1.5, lo + 5.0))
        boxes += wall_x(10.6, lo, hi, doors=(lo + 2.0, lo + 6.0))
        boxes += wall_y(9.3, lo, hi, doors=(lo + 1.0, lo + 6.5))
        boxes += wall_y(10.6, lo, hi, doors=(lo + 3.0,))
    # Each quadrant (9.2 m square) split into rooms by walls with doors.
    for qx in (0.1, 10.7):
        for qy in (0.1, 10.7):
            boxes += wall_y(qx + 4.6, qy, qy + 9.2, doors=(qy + 2.0,))
            boxes += wall_x(qy + 4.6, qx, qx + 4.6, doors=(qx + 1.6,))
            # Furniture, clear of the doors: a desk and a shelf per small room, a
            # table and two desks in the big one.
            for rx, ry in ((qx, qy), (qx, qy + 4.7)):
                boxes.append((rx + 0.6, ry + 0.6, rx + 2.2, ry + 1.4))
                boxes.append((rx + 0.2, ry + 2.4, rx + 0.7, ry + 4.0))
            boxes.append((qx + 6.0, qy + 4.0, qx + 7.6, qy + 4.8))
            boxes.append((qx + 5.5, qy + 7.0, qx + 6.5, qy + 7.6))
            boxes.append((qx + 5.5, qy + 1.5, qx + 6.5, qy + 2.1))
    return boxes


def boxes_map(boxes: list[Box], width: float, height: float) -> OccupancyMap:
    """Rasterise solid boxes on a ``width`` x ``height`` m floor at RESOLUTION."""
    b = np.array(boxes, np.float64)
    world = types.SimpleNamespace(
        segments=np.zeros((0, 4)),
        segment_mask=np.zeros(0, bool),
        circles=np.zeros((0, 3)),
        circle_mask=np.zeros(0, bool),
        boxes=b,
        box_mask=np.ones(len(b), bool),
        bounds=np.array([0.0, 0.0, width, height]),
    )
    return rasterize(world, RESOLUTION)


def office_map() -> OccupancyMap:
    """The office, 200 x 160 cells."""
    return boxes_map(office_boxes(), 10.0, 8.0)


def building_map() -> OccupancyMap:
    """The building, 400 x 400 cells."""
    return boxes_map(building_boxes(), 20.0, 20.0)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OFFICE_PATH, help="office yaml to write")
    ap.add_argument("--building", type=Path, help="write the building map here instead")
    args = ap.parse_args(argv)
    m, out = (building_map(), args.building) if args.building else (office_map(), args.out)
    path = save_map(m, out)
    h, w = m.occupied.shape
    print(f"{path}: {w} x {h} cells, {int(m.occupied.sum())} occupied")


if __name__ == "__main__":
    main()
