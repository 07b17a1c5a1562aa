"""ROS occupancy-grid maps (``map.yaml`` + a PGM/PNG image), pure NumPy.

A map is read as ROS map_server reads it (ROS 1 ``map_server/src/image_loader.cpp`` and
``main.cpp``, Nav2 ``nav2_map_server/src/map_io.cpp``)::

    image: office.pgm          # relative to this yaml's folder, or absolute
    resolution: 0.05           # m per cell
    origin: [0.0, 0.0, 0.0]    # x, y, yaw of the lower-left corner of the bottom-left cell
    negate: 0                  # 1: white is occupied, black is free
    occupied_thresh: 0.65      # occupancy probability above which a cell is occupied
    free_thresh: 0.196         # ... below which it is free (in between: unknown)
    mode: trinary              # optional: trinary (default), scale or raw
    size: [10.0, 8.0]          # optional, jaxnav only: width, height in m, checked

Per pixel (channels averaged, as map_server does; ``maxval`` is 255, or 65535 for a
16-bit image):

* ``trinary`` (default): ``avg`` is the mean of the colour channels *and* of alpha when
  the image has one (both map_servers keep this quirk). ``p = (maxval - avg) / maxval``
  (``avg / maxval`` when negate); occupied if ``p > occupied_thresh``, free if
  ``p < free_thresh``, otherwise unknown. The comparisons are strict and ``p`` is
  computed with ROS 1's exact expression, so a pixel right at a threshold is unknown.
* ``scale``: ``avg`` leaves alpha out; the same thresholds. ROS keeps the middle band as
  a cost 1..99; jaxnav has no graded cells, so the band is ``unknown`` (and
  ``OccupancyMap.blocked(unknown_is)`` decides). A pixel that is not fully opaque is
  unknown (Nav2; ROS 1 only looked at alpha inside the middle band, where it makes no
  difference here).
* ``raw``: the pixel is the occupancy in percent: ``v = round(avg * 255 / maxval)``
  (Nav2). ``v > 100`` is unknown (map_server: -1, map_saver writes 255 for it); otherwise
  ``v / 100`` is thresholded as above (occupied if ``v / 100 > occupied_thresh``, free if
  ``v / 100 < free_thresh``, unknown in between). ``negate: 1`` with ``raw`` is refused:
  ROS 1 inverts raw values and Nav2 ignores negate, so the file means different maps.

The image's top row is the map's far (+y) edge: ``OccupancyMap`` row 0 is the image's
bottom row. Colour images are averaged over R, G, B (a palette image over its colours,
as Nav2 does; ROS 1 used the palette index). Every error names the file and the field,
e.g. ``map.yaml: free_thresh: must be < occupied_thresh (0.65), got 0.7``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from jaxnav.config import ConfigError

MODES = ("trinary", "scale", "raw")
REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
EXAMPLE = {  # what map_saver writes, for the "missing field" messages
    "image": "map.pgm",
    "resolution": "0.05",
    "origin": "[0.0, 0.0, 0.0]",
    "negate": "0",
    "occupied_thresh": "0.65",
    "free_thresh": "0.196",
}
# map_saver's pixel values and thresholds (ROS 1 map_saver.cpp; Nav2 writes the same
# pixels). 205 gives p = 50/255 = 0.196078.. which lies in [free_thresh, occupied_thresh].
OCCUPIED_PIXEL, UNKNOWN_PIXEL, FREE_PIXEL = 0, 205, 254
SAVE_OCCUPIED_THRESH, SAVE_FREE_THRESH = 0.65, 0.196
# Rasterising: a coordinate within EPS cells of a cell edge counts as on it, so float32
# worlds (jax) and decimal coordinates (2.45 / 0.05 = 49.000000000000007) land on the
# grid the way they were meant to (5 um at 5 cm).
EPS = 1e-4


class MapFileError(ConfigError):
    """A malformed ROS map file (yaml or image). ``file`` and ``field`` name the culprit."""

    def __init__(self, file: str | Path, field: str, message: str):
        self.file = str(file)
        self.field = field
        super().__init__("env.scenario.map", f"{file}: {field}: {message}")


@dataclasses.dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid. Cell ``(r, c)`` covers ``x in origin.x + [c, c+1] * resolution``,
    ``y in origin.y + [r, r+1] * resolution`` (for yaw 0; ROS rotates the grid about the
    origin by yaw).

    Attributes:
        occupied: (H, W) bool; row 0 is the lowest y (the image's bottom row), column 0
            the lowest x.
        unknown: (H, W) bool, neither free nor occupied; never True where occupied is.
        resolution: m per cell.
        origin: ``(x, y, yaw)`` of the lower-left corner of cell (0, 0), m and rad.
        path: the yaml it was loaded from, ``''`` if built in memory.
    """

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: str = ""

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied, bool)
        unk = np.asarray(self.unknown, bool)
        if occ.ndim != 2 or occ.shape != unk.shape or occ.size == 0:
            raise ValueError(f"occupied {occ.shape} and unknown {unk.shape}: need equal (H, W)")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ValueError(f"resolution must be a finite number > 0 m, got {self.resolution}")
        if (occ & unk).any():
            raise ValueError("a cell cannot be both occupied and unknown")
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "unknown", unk)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` in cells."""
        return self.occupied.shape

    @property
    def size(self) -> tuple[float, float]:
        """``(width, height)`` in m: ``(W * resolution, H * resolution)``."""
        h, w = self.occupied.shape
        return (w * self.resolution, h * self.resolution)

    def blocked(self, unknown_is: str = "obstacle") -> np.ndarray:
        """(H, W) bool cells a robot may not enter: occupied, plus unknown when
        ``unknown_is == "obstacle"`` (``"free"``: unknown cells are driveable)."""
        if unknown_is == "obstacle":
            return self.occupied | self.unknown
        if unknown_is == "free":
            return self.occupied.copy()
        raise MapFileError(
            self.path or "<in-memory map>",
            "unknown_is",
            f"must be 'obstacle' or 'free', got {unknown_is!r}",
        )


# ---------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------


def load_map(path: str | Path) -> OccupancyMap:
    """Read a ROS ``map.yaml`` and its image (see the module docstring). Raises
    MapFileError naming the file and the field."""
    import yaml

    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise MapFileError(path, "<file>", f"cannot read: {e.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise MapFileError(path, "<file>", f"not valid YAML: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise MapFileError(path, "<top>", f"expected a mapping with {', '.join(REQUIRED)}")
    for k in REQUIRED:
        if k not in data:
            raise MapFileError(
                path,
                k,
                f"missing field; add e.g. '{k}: {EXAMPLE[k]}' "
                f"(a ROS map yaml needs {', '.join(REQUIRED)})",
            )

    image = data["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapFileError(path, "image", f"expected the image file name, got {image!r}")
    image_path = Path(image)
    if not image_path.is_absolute():  # map_server: relative to the yaml's folder
        image_path = path.parent / image_path
    resolution = _number(path, "resolution", data["resolution"])
    if resolution <= 0:
        raise MapFileError(path, "resolution", f"must be > 0 m per cell, got {resolution}")
    origin = data["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapFileError(path, "origin", f"expected [x, y, yaw], got {origin!r}")
    ox, oy, oyaw = (_number(path, "origin", v) for v in origin)
    negate = data["negate"]
    if negate not in (0, 1) or isinstance(negate, float):  # True/False are 1/0
        raise MapFileError(path, "negate", f"expected 0 or 1, got {negate!r}")
    occ_th = _number(path, "occupied_thresh", data["occupied_thresh"])
    free_th = _number(path, "free_thresh", data["free_thresh"])
    for k, v in (("occupied_thresh", occ_th), ("free_thresh", free_th)):
        if not 0 <= v <= 1:
            raise MapFileError(path, k, f"is a probability, must be in [0, 1], got {v}")
    if free_th >= occ_th:
        raise MapFileError(
            path, "free_thresh", f"must be < occupied_thresh ({occ_th}), got {free_th}"
        )
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise MapFileError(
            path, "mode", f"expected one of {', '.join(MODES)} (default trinary), got {mode!r}"
        )
    if mode == "raw" and negate:
        raise MapFileError(
            path,
            "negate",
            "1 with mode: raw is ambiguous (ROS 1 inverts raw values, Nav2 ignores "
            "negate); store the raw values as they are and set negate: 0",
        )
    size = data.get("size")
    if size is not None:
        if not isinstance(size, (list, tuple)) or len(size) != 2:
            raise MapFileError(path, "size", f"expected [width, height] in m, got {size!r}")
        size = tuple(_number(path, "size", v) for v in size)
        if min(size) <= 0:
            raise MapFileError(path, "size", f"width and height must be > 0 m, got {list(size)}")

    colour, alpha, maxval = _read_image(path, image_path)
    occupied, unknown = _classify(colour, alpha, maxval, mode, bool(negate), occ_th, free_th)
    h, w = occupied.shape
    if size is not None and not all(
        math.isclose(s, n * resolution, rel_tol=1e-6, abs_tol=1e-9) for s, n in zip(size, (w, h))
    ):
        raise MapFileError(
            path,
            "resolution",
            f"the {w}x{h}-pixel image at {resolution:g} m/pixel is "
            f"{w * resolution:g} x {h * resolution:g} m but size says {size[0]:g} x "
            f"{size[1]:g} m; set resolution to size / pixels "
            f"({size[0] / w:g} in x, {size[1] / h:g} in y) or fix size",
        )
    # The image's first row is the far (+y) edge; map_server stores it last.
    return OccupancyMap(
        occupied=occupied[::-1].copy(),
        unknown=unknown[::-1].copy(),
        resolution=resolution,
        origin=(ox, oy, oyaw),
        path=str(path),
    )


def _number(file: Path, field: str, value: Any) -> float:
    """A finite float. Numeric strings are accepted because yaml-cpp (map_server) reads
    YAML 1.2 floats such as ``5e-2`` that PyYAML (YAML 1.1) leaves as strings."""
    if isinstance(value, bool):
        raise MapFileError(file, field, f"expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MapFileError(file, field, f"expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise MapFileError(file, field, f"must be finite, got {value!r}")
    return v


def _read_image(file: Path, image: Path) -> tuple[np.ndarray, np.ndarray | None, float]:
    """(H, W, n) float64 colour channels, (H, W) alpha or None, and the full-scale value
    (255, or 65535 for 16-bit images), in the image's row order (top row first)."""
    from PIL import Image, UnidentifiedImageError

    if not image.is_file():
        raise MapFileError(
            file,
            "image",
            f"{image} not found (a relative image is read from the yaml's folder)",
        )
    try:
        with Image.open(image) as im:
            im.load()
            return _channels(file, im)
    except (OSError, UnidentifiedImageError, SyntaxError, ValueError) as e:
        # SyntaxError: Pillow's PNM/PNG parsers raise it for a broken header.
        raise MapFileError(file, "image", f"cannot read {image} as an image: {e}") from None


def _channels(file: Path, im: Any) -> tuple[np.ndarray, np.ndarray | None, float]:
    mode = im.mode
    if mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):
        # 16-bit PGM/PNG (Pillow scales a PGM's maxval to 65535); Nav2 reads these at
        # full depth, ROS 1 (SDL_image) cannot read them at all.
        a = np.asarray(im).astype(np.float64)
        if a.min() < 0 or a.max() > 65535:
            raise MapFileError(file, "image", "32-bit integer images are not supported")
        return a[..., None], None, 65535.0
    if mode == "1":
        im = im.convert("L")
    elif mode in ("P", "PA"):
        im = im.convert("RGBA" if mode == "PA" or "transparency" in im.info else "RGB")
    elif mode not in ("L", "LA", "RGB", "RGBA"):
        if mode in ("F", "I;16S") or mode.startswith("I"):
            raise MapFileError(file, "image", f"unsupported pixel format {mode!r}")
        im = im.convert("RGB")  # CMYK, YCbCr, ... as a colour image
    a = np.asarray(im).astype(np.float64)
    if im.mode == "L":
        return a[..., None], None, 255.0
    if im.mode == "LA":
        # map_server sees grey+alpha as RGBA: three equal colour channels.
        return np.repeat(a[..., :1], 3, axis=-1), a[..., 1], 255.0
    if im.mode == "RGBA":
        return a[..., :3], a[..., 3], 255.0
    return a, None, 255.0


def _classify(
    colour: np.ndarray,
    alpha: np.ndarray | None,
    maxval: float,
    mode: str,
    negate: bool,
    occ_th: float,
    free_th: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) occupied and unknown from the image's channels (see the module docstring)."""
    n = colour.shape[-1]
    total = colour.sum(axis=-1)  # integers: exact
    if mode == "trinary" and alpha is not None:
        avg = (total + alpha) / (n + 1)
    else:
        avg = total / n
    if mode == "raw":
        # Nav2: round(shade * 255), std::round (half away from zero).
        v = np.floor(avg / maxval * 255 + 0.5)
        p = v / 100.0
        valid = v <= 100
        occupied = valid & (p > occ_th)
        free = valid & (p < free_th)
        return occupied, ~occupied & ~free
    if negate:
        avg = maxval - avg  # ROS 1's exact sequence of operations
    p = (maxval - avg) / maxval
    occupied = p > occ_th
    free = p < free_th
    if mode == "scale" and alpha is not None:
        opaque = alpha >= 255
        occupied &= opaque
        free &= opaque
    return occupied, ~occupied & ~free


# ---------------------------------------------------------------------------------------
# Rasterising and saving
# ---------------------------------------------------------------------------------------


def rasterize(world: Any, resolution: float) -> OccupancyMap:
    """The grid covering ``world.bounds`` (xmin, ymin, xmax, ymax), ``resolution`` m per
    cell: W = ceil(width / resolution), H = ceil(height / resolution), origin (xmin, ymin).

    ``world`` is a :class:`jaxnav.sim.types.World` (jax or NumPy leaves, one world, not a
    batch) or anything with its fields (``boxes``/``box_mask`` optional; a ``WorldFile``'s
    ``arena`` (w, h) stands for bounds (0, 0, w, h)). A cell is occupied when an unmasked
    primitive meets it:

    * wall segments (zero area) meet the *closed* cell square: a wall along a cell edge
      marks the cells on both sides, and one ending on a cell corner marks all four, so a
      wall is never thinner on the grid than in the world;
    * boxes and pillars mark a cell when their interior overlaps it with positive area: a
      box aligned with the grid covers exactly its cells, a pillar tangent to a cell
      leaves it free.

    Coordinates within ``EPS`` cells of an edge count as on it. No cell is unknown; the
    arena outside ``bounds`` is not in the grid (a last row/column that sticks out past
    xmax/ymax is filled like any other).
    """
    res = float(resolution)
    if not (math.isfinite(res) and res > 0):
        raise ValueError(f"resolution must be a finite number > 0 m, got {resolution}")
    if hasattr(world, "bounds"):
        bounds = np.asarray(world.bounds, np.float64).reshape(-1)
    else:
        bounds = np.array([0.0, 0.0, *np.asarray(world.arena, np.float64).reshape(-1)])
    if bounds.shape != (4,) or not (bounds[2] > bounds[0] and bounds[3] > bounds[1]):
        raise ValueError(f"bounds must be (xmin, ymin, xmax, ymax) of one world, got {bounds}")
    x0, y0 = bounds[0], bounds[1]
    w = max(1, math.ceil((bounds[2] - x0) / res - EPS))
    h = max(1, math.ceil((bounds[3] - y0) / res - EPS))
    occ = np.zeros((h, w), bool)

    def rows(name: str, mask_name: str, width: int) -> np.ndarray:
        """The (n, width) unmasked rows of ``world.<name>``, float64 (m)."""
        if getattr(world, name, None) is None:
            return np.zeros((0, width))
        a = np.asarray(getattr(world, name), np.float64).reshape(-1, width)
        mask = getattr(world, mask_name, None)
        if mask is not None:
            a = a[np.asarray(mask, bool).reshape(-1)]
        return a

    to_cells = lambda a, cols: (a - np.array(cols)) / res
    boxes = to_cells(rows("boxes", "box_mask", 4), [x0, y0, x0, y0])
    circles = rows("circles", "circle_mask", 3)
    circles = np.column_stack([to_cells(circles[:, :2], [x0, y0]), circles[:, 2] / res])
    segments = to_cells(rows("segments", "segment_mask", 4), [x0, y0, x0, y0])
    _rasterize_boxes(occ, boxes)
    for cx, cy, r in circles:
        _rasterize_circle(occ, cx, cy, r)
    for seg in segments:
        _rasterize_segment(occ, seg)
    return OccupancyMap(occ, np.zeros_like(occ), res, (float(x0), float(y0), 0.0))


def _rasterize_boxes(occ: np.ndarray, boxes: np.ndarray) -> None:
    """Mark cells whose square overlaps a (K, 4) box (cell units) by more than EPS in x
    and y: (H, K) row hits @ (K, W) column hits."""
    if len(boxes) == 0:
        return
    h, w = occ.shape
    c, r = np.arange(w), np.arange(h)
    cols = (c[None] + 1 > boxes[:, :1] + EPS) & (c[None] < boxes[:, 2:3] - EPS)  # (K, W)
    rws = (r[None] + 1 > boxes[:, 1:2] + EPS) & (r[None] < boxes[:, 3:4] - EPS)  # (K, H)
    occ |= (rws.T.astype(np.int32) @ cols.astype(np.int32)) > 0


def _window(lo: float, hi: float, n: int) -> np.ndarray:
    """Cell indices in [0, n) that may meet the interval [lo, hi] (cell units)."""
    return np.arange(max(0, math.floor(lo - EPS) - 1), min(n, math.floor(hi + EPS) + 2))


def _rasterize_circle(occ: np.ndarray, cx: float, cy: float, r: float) -> None:
    """Mark cells whose closest point to (cx, cy) is nearer than r - EPS (cell units)."""
    c = _window(cx - r, cx + r, occ.shape[1])
    rw = _window(cy - r, cy + r, occ.shape[0])
    if len(c) == 0 or len(rw) == 0 or r <= EPS:
        return
    dx = np.maximum(np.maximum(c - cx, cx - (c + 1)), 0.0)
    dy = np.maximum(np.maximum(rw - cy, cy - (rw + 1)), 0.0)
    hit = dy[:, None] ** 2 + dx[None] ** 2 < (r - EPS) ** 2
    occ[rw[0] : rw[-1] + 1, c[0] : c[-1] + 1] |= hit


def _rasterize_segment(occ: np.ndarray, seg: np.ndarray) -> None:
    """Mark cells whose closed square, grown by EPS, meets the segment (cell units):
    separating axes x, y (bounding boxes) and the segment's normal."""
    ax, ay, bx, by = seg
    c = _window(min(ax, bx), max(ax, bx), occ.shape[1])
    rw = _window(min(ay, by), max(ay, by), occ.shape[0])
    if len(c) == 0 or len(rw) == 0:
        return
    hit_c = (c + 1 + EPS >= min(ax, bx)) & (c - EPS <= max(ax, bx))
    hit_r = (rw + 1 + EPS >= min(ay, by)) & (rw - EPS <= max(ay, by))
    hit = hit_r[:, None] & hit_c[None]
    length = math.hypot(bx - ax, by - ay)
    if length > 0:
        nx, ny = -(by - ay) / length, (bx - ax) / length
        centre = ((c + 0.5 - ax) * nx)[None] + ((rw + 0.5 - ay) * ny)[:, None]
        hit &= np.abs(centre) <= (0.5 + EPS) * (abs(nx) + abs(ny))
    occ[rw[0] : rw[-1] + 1, c[0] : c[-1] + 1] |= hit


def _yaml_float(v: float) -> str:
    """repr, with a '.' in the mantissa so YAML 1.1 readers (PyYAML) see a float."""
    s = repr(float(v))
    if "e" in s and "." not in s.split("e")[0]:
        m, e = s.split("e")
        s = f"{m}.0e{e}"
    return s


def save_map(world_or_map: Any, path: str | Path, resolution: float = 0.05) -> Path:
    """Write ``path`` (the yaml; ``.yaml`` is appended unless it ends in .yaml/.yml) and a
    trinary P5 PGM of the same stem next to it, as map_saver does (occupied 0, free 254,
    unknown 205; occupied_thresh 0.65, free_thresh 0.196). A World is rasterised at
    ``resolution`` m per cell; an OccupancyMap keeps its own. Returns the yaml path;
    ``load_map`` of it gives back the same occupied and unknown cells."""
    m = world_or_map
    if not isinstance(m, OccupancyMap):
        m = rasterize(m, resolution)
    path = Path(path)
    if path.suffix.lower() not in (".yaml", ".yml"):
        path = path.with_name(path.name + ".yaml")
    path.parent.mkdir(parents=True, exist_ok=True)
    image = path.with_suffix(".pgm")
    pixels = np.full(m.occupied.shape, FREE_PIXEL, np.uint8)
    pixels[m.unknown] = UNKNOWN_PIXEL
    pixels[m.occupied] = OCCUPIED_PIXEL
    h, w = pixels.shape
    header = f"P5\n# CREATOR: jaxnav save_map {m.resolution:.3f} m/pix\n{w} {h}\n255\n"
    # Image rows run from the far (+y) edge down.
    image.write_bytes(header.encode("ascii") + np.ascontiguousarray(pixels[::-1]).tobytes())
    x, y, yaw = m.origin
    path.write_text(
        f"image: {image.name}\n"
        f"mode: trinary\n"
        f"resolution: {_yaml_float(m.resolution)}\n"
        f"origin: [{_yaml_float(x)}, {_yaml_float(y)}, {_yaml_float(yaw)}]\n"
        f"negate: 0\n"
        f"occupied_thresh: {SAVE_OCCUPIED_THRESH}\n"
        f"free_thresh: {SAVE_FREE_THRESH}\n"
    )
    return path
