"""ROS occupancy-grid map files: map_server's reading rules, errors, save/load, rasterising.

NumPy and Pillow only; every expected grid below is worked out by hand.
"""

from __future__ import annotations

import importlib.util
import types
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from jaxnav.scenarios.map_file import (
    MapFileError,
    OccupancyMap,
    load_map,
    rasterize,
    save_map,
)

ROOT = Path(__file__).resolve().parent.parent

# A 3 x 2 grey image, top row first. With occupied_thresh 0.6 (= 153/255) and free_thresh
# 0.2 (= 51/255), p = (255 - v) / 255 hits both thresholds exactly at v = 102 and v = 204.
PIXELS = np.array([[0, 102, 101], [204, 205, 255]], np.uint8)


def write_pgm(path: Path, pixels: np.ndarray, kind: str = "P5") -> Path:
    h, w = pixels.shape
    if kind == "P5":
        path.write_bytes(f"P5\n{w} {h}\n255\n".encode() + pixels.tobytes())
    elif kind == "P2":
        rows = "\n".join(" ".join(str(v) for v in row) for row in pixels)
        path.write_text(f"P2\n# ascii\n{w} {h}\n255\n{rows}\n")
    else:
        Image.fromarray(pixels).save(path)
    return path


def write_yaml(path: Path, image: str | Path | None, **fields) -> Path:
    """A map yaml with working defaults; a field set to None is left out."""
    data = {
        "image": None if image is None else str(image),
        "resolution": 0.5,
        "origin": "[-1.0, 2.0, 0.0]",
        "negate": 0,
        "occupied_thresh": 0.6,
        "free_thresh": 0.2,
        **fields,
    }
    path.write_text("".join(f"{k}: {v}\n" for k, v in data.items() if v is not None))
    return path


def load(tmp_path: Path, pixels: np.ndarray, kind: str = "P5", **fields) -> OccupancyMap:
    name = {"P5": "m.pgm", "P2": "m.pgm", "PNG": "m.png"}[kind]
    write_pgm(tmp_path / name, pixels, kind)
    return load_map(write_yaml(tmp_path / "m.yaml", name, **fields))


# ---------------------------------------------------------------------------------------
# Reading as map_server does
# ---------------------------------------------------------------------------------------


def test_trinary_thresholds_and_flip(tmp_path):
    m = load(tmp_path, PIXELS)
    # p: 1.0 occupied, 0.6 (= thresh, strict >) unknown, 0.604 occupied; 0.2 (= thresh,
    # strict <) unknown, 0.196 free, 0 free. Row 0 of the map is the image's bottom row.
    assert m.occupied.tolist() == [[False, False, False], [True, False, True]]
    assert m.unknown.tolist() == [[True, False, False], [False, True, False]]
    assert m.resolution == 0.5 and m.origin == (-1.0, 2.0, 0.0)
    assert m.size == (1.5, 1.0) and m.shape == (2, 3)
    assert m.path == str(tmp_path / "m.yaml")


def test_negate(tmp_path):
    # p = v / 255; ties at v = 153 (0.6) and v = 51 (0.2).
    px = np.array([[0, 153, 154], [51, 50, 255]], np.uint8)
    m = load(tmp_path, px, negate=1)
    assert m.occupied.tolist() == [[False, False, True], [False, False, True]]
    assert m.unknown.tolist() == [[True, False, False], [False, True, False]]
    # negate may be written as a YAML bool (Nav2 accepts both).
    assert (load(tmp_path, px, negate="true").occupied == m.occupied).all()


def test_scale_mode_matches_trinary_on_grey(tmp_path):
    m = load(tmp_path, PIXELS, mode="scale")
    t = load(tmp_path, PIXELS, mode="trinary")
    assert (m.occupied == t.occupied).all() and (m.unknown == t.unknown).all()


def test_alpha_and_colour(tmp_path):
    # RGBA: trinary averages alpha in with R, G, B; scale leaves it out and makes any
    # pixel that is not fully opaque unknown (Nav2).
    px = np.array(
        [
            [[0, 0, 0, 255], [0, 0, 0, 0], [255, 255, 255, 0]],
            [[255, 255, 255, 255], [30, 60, 90, 255], [255, 255, 255, 254]],
        ],
        np.uint8,
    )
    Image.fromarray(px, "RGBA").save(tmp_path / "c.png")
    yaml = write_yaml(tmp_path / "c.yaml", "c.png", occupied_thresh=0.65, free_thresh=0.196)
    t = load_map(yaml)
    # trinary averages: 63.75 (p 0.75 occ), 0 (occ), 191.25 (p 0.25 unknown),
    # 255 (free), 108.75 (p 0.574 unknown), 254.75 (free); bottom image row first.
    assert t.occupied.tolist() == [[False, False, False], [True, True, False]]
    assert t.unknown.tolist() == [[False, True, False], [False, False, True]]
    s = load_map(write_yaml(tmp_path / "c.yaml", "c.png", mode="scale"))
    # scale averages R, G, B: 0, 0 (transparent), 255 (transparent), 255, 60 (p 0.765),
    # 255 (alpha 254)
    assert s.occupied.tolist() == [[False, True, False], [True, False, False]]
    assert s.unknown.tolist() == [[False, False, True], [False, True, True]]


def test_raw_mode(tmp_path):
    # Values are occupancy percent; the same strict thresholds on v / 100; v > 100 is
    # map_server's -1 (unknown).
    px = np.array([[0, 65, 66], [20, 19, 255]], np.uint8)
    m = load(tmp_path, px, mode="raw", occupied_thresh=0.65, free_thresh=0.2)
    assert m.occupied.tolist() == [[False, False, False], [False, False, True]]
    assert m.unknown.tolist() == [[True, False, True], [False, True, False]]
    px = np.array([[100, 101, 50]], np.uint8)
    m = load(tmp_path, px, mode="raw", occupied_thresh=0.65, free_thresh=0.2)
    assert m.occupied.tolist() == [[True, False, False]]
    assert m.unknown.tolist() == [[False, True, True]]


def test_p5_p2_png_agree(tmp_path):
    grids = []
    for kind in ("P5", "P2", "PNG"):
        m = load(tmp_path, PIXELS, kind)
        grids.append((m.occupied.tolist(), m.unknown.tolist()))
    assert grids[0] == grids[1] == grids[2]


def test_16_bit_pgm(tmp_path):
    # maxval 65535: p = (65535 - v) / 65535 is exactly 0.6 at v = 26214, 0.2 at 52428.
    px = np.array([[0, 26214, 26213], [52428, 52429, 65535]], ">u2")
    (tmp_path / "w.pgm").write_bytes(b"P5\n3 2\n65535\n" + px.tobytes())
    m = load_map(write_yaml(tmp_path / "w.yaml", "w.pgm"))
    assert m.occupied.tolist() == [[False, False, False], [True, False, True]]
    assert m.unknown.tolist() == [[True, False, False], [False, True, False]]


def test_relative_and_absolute_image_paths(tmp_path, monkeypatch):
    (tmp_path / "img").mkdir()
    (tmp_path / "elsewhere").mkdir()
    write_pgm(tmp_path / "img" / "a.pgm", PIXELS)
    absolute = write_pgm(tmp_path / "elsewhere" / "b.pgm", PIXELS)
    monkeypatch.chdir(tmp_path / "elsewhere")  # relative means: to the yaml, not the cwd
    rel = load_map(write_yaml(tmp_path / "rel.yaml", "img/a.pgm"))
    ab = load_map(write_yaml(tmp_path / "img" / "abs.yaml", absolute))
    assert (rel.occupied == ab.occupied).all() and rel.occupied.any()


ERRORS = [
    ({"image": None}, "image"),
    ({"resolution": None}, "resolution"),
    ({"origin": None}, "origin"),
    ({"negate": None}, "negate"),
    ({"occupied_thresh": None}, "occupied_thresh"),
    ({"free_thresh": None}, "free_thresh"),
    ({"image": "missing.pgm"}, "image"),
    ({"image": "not_an_image.pgm"}, "image"),
    ({"image": "''"}, "image"),
    ({"resolution": "abc"}, "resolution"),
    ({"resolution": "true"}, "resolution"),
    ({"resolution": "-0.05"}, "resolution"),
    ({"resolution": "0"}, "resolution"),
    ({"resolution": ".nan"}, "resolution"),
    ({"origin": "[0.0, 0.0]"}, "origin"),
    ({"origin": "[0.0, .inf, 0.0]"}, "origin"),
    ({"origin": "[0.0, x, 0.0]"}, "origin"),
    ({"negate": "2"}, "negate"),
    ({"occupied_thresh": "1.5"}, "occupied_thresh"),
    ({"free_thresh": "-0.1"}, "free_thresh"),
    ({"free_thresh": "0.7"}, "free_thresh"),  # >= occupied_thresh
    ({"mode": "binary"}, "mode"),
    ({"mode": "raw", "negate": 1}, "negate"),
    ({"size": "[1.5, 1.0, 3.0]"}, "size"),
    ({"size": "[1.5, 0.0]"}, "size"),
    ({"size": "[2.0, 1.0]"}, "resolution"),  # 3 x 2 pixels x 0.5 m is 1.5 x 1.0 m
]


@pytest.mark.parametrize(
    "fields, field", ERRORS, ids=[f"{f}-{i}" for i, (_, f) in enumerate(ERRORS)]
)
def test_errors_name_file_and_field(tmp_path, fields, field):
    write_pgm(tmp_path / "m.pgm", PIXELS)
    (tmp_path / "not_an_image.pgm").write_text("hello")
    yaml = write_yaml(tmp_path / "m.yaml", fields.pop("image", "m.pgm"), **fields)
    with pytest.raises(MapFileError) as e:
        load_map(yaml)
    assert e.value.field == field and e.value.file == str(yaml)
    assert str(e.value).startswith(f"env.scenario.map: {yaml}: {field}: ")


def test_size_that_agrees_and_yaml_errors(tmp_path):
    assert load(tmp_path, PIXELS, size="[1.5, 1.0]").size == (1.5, 1.0)
    for text, field in (("image: [", "<file>"), ("- a list", "<top>")):
        (tmp_path / "bad.yaml").write_text(text)
        with pytest.raises(MapFileError, match=field):
            load_map(tmp_path / "bad.yaml")
    with pytest.raises(MapFileError, match="<file>: cannot read"):
        load_map(tmp_path / "nope.yaml")


def test_blocked_and_unknown_is(tmp_path):
    m = load(tmp_path, PIXELS)
    assert (m.blocked() == (m.occupied | m.unknown)).all()
    assert (m.blocked("free") == m.occupied).all()
    with pytest.raises(MapFileError, match="unknown_is"):
        m.blocked("maybe")


# ---------------------------------------------------------------------------------------
# Saving and rasterising
# ---------------------------------------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    kind = rng.integers(0, 3, size=(7, 11))
    m = OccupancyMap(kind == 1, kind == 2, 0.1, (-1.5, 2.25, 0.0))
    path = save_map(m, tmp_path / "sub" / "rt.yaml")
    assert path == tmp_path / "sub" / "rt.yaml"
    text = path.read_text()
    assert "image: rt.pgm\n" in text and "free_thresh: 0.196\n" in text
    back = load_map(path)
    assert (back.occupied == m.occupied).all() and (back.unknown == m.unknown).all()
    assert back.resolution == 0.1 and back.origin == m.origin
    # map_saver's pixel values, image top row = the map's last row.
    img = np.asarray(Image.open(tmp_path / "sub" / "rt.pgm"))
    assert set(np.unique(img)) <= {0, 205, 254}
    assert (img[::-1] == np.where(kind == 1, 0, np.where(kind == 2, 205, 254))).all()


def world(segments=(), circles=(), boxes=(), bounds=(0.0, 0.0, 4.0, 3.0), masked=False):
    """A World-like namespace (numpy leaves); ``masked`` adds one masked-out primitive of
    each kind covering everything, which must be ignored."""
    rows = lambda a, w: np.array(list(a) + ([[0.0, 0.0, 4.0, 3.0, 9.0][:w]] if masked else []))
    mask = lambda a: np.arange(len(a) + masked) < len(a)
    return types.SimpleNamespace(
        segments=rows(segments, 4).reshape(-1, 4),
        segment_mask=mask(segments),
        circles=rows(circles, 3).reshape(-1, 3),
        circle_mask=mask(circles),
        boxes=rows(boxes, 4).reshape(-1, 4),
        box_mask=mask(boxes),
        bounds=np.array(bounds, np.float32),
    )


def cells(m: OccupancyMap) -> set[tuple[int, int]]:
    return {(int(r), int(c)) for r, c in zip(*np.nonzero(m.occupied))}


def test_rasterize_box_circle_segment():
    # 4 m x 3 m at 0.25 m: 16 x 12 cells; cell (r, c) covers [c, c+1] x [r, r+1] * 0.25.
    res = 0.25
    box = cells(rasterize(world(boxes=[(1.0, 0.5, 2.0, 1.5)], masked=True), res))
    assert box == {(r, c) for r in range(2, 6) for c in range(4, 8)}  # exactly its cells
    # Pillar at (3, 2) r 0.3 = (12, 8) r 1.2 cells: the 4 cells at that corner, and the
    # 8 edge neighbours at distance 1; the diagonal ones (distance 1.41) stay free.
    circle = cells(rasterize(world(circles=[(3.0, 2.0, 0.3)]), res))
    core = {(r, c) for r in (7, 8) for c in (11, 12)}
    ring = {(r, c) for r in (7, 8) for c in (10, 13)} | {(r, c) for r in (6, 9) for c in (11, 12)}
    assert circle == core | ring
    # A wall along y = 2.5 (a cell edge, between rows 9 and 10) from x = 0.5 to 1.5 (cell
    # edges): closed squares, so both rows and the cells touching its ends (cols 1..6).
    edge = cells(rasterize(world(segments=[(0.5, 2.5, 1.5, 2.5)], masked=True), res))
    assert edge == {(r, c) for r in (9, 10) for c in range(1, 7)}
    # A diagonal (12.2, 0.2) -> (13.8, 1.4) in cells: crosses u = 13 at v = 0.8 and
    # v = 1 at u = 13.27.
    diag = cells(rasterize(world(segments=[(3.05, 0.05, 3.45, 0.35)]), res))
    assert diag == {(0, 12), (0, 13), (1, 13)}
    m = rasterize(world(boxes=[(1.0, 0.5, 2.0, 1.5)]), res)
    assert m.shape == (12, 16) and m.origin == (0.0, 0.0, 0.0) and not m.unknown.any()


def test_rasterize_bounds_and_save(tmp_path):
    # Origin at the bounds' corner; a size that is not a whole number of cells rounds up.
    m = rasterize(world(boxes=[(-1.0, 1.0, -0.5, 1.5)], bounds=(-2.0, 1.0, 0.1, 2.0)), 0.5)
    assert m.shape == (2, 5) and m.origin == (-2.0, 1.0, 0.0)
    assert cells(m) == {(0, 2)}
    path = save_map(world(boxes=[(1.0, 0.5, 2.0, 1.5)]), tmp_path / "w", resolution=0.25)
    assert path.name == "w.yaml"
    assert cells(load_map(path)) == {(r, c) for r in range(2, 6) for c in range(4, 8)}


def test_office_map_is_up_to_date():
    spec = importlib.util.spec_from_file_location("mk", ROOT / "scripts" / "make_office_map.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    m = load_map(ROOT / "jaxnav" / "configs" / "maps" / "office.yaml")
    assert m.shape == (160, 200) and m.resolution == 0.05 and m.size == pytest.approx((10.0, 8.0))
    assert (m.occupied == mk.office_map().occupied).all() and not m.unknown.any()
    assert m.occupied[0].all() and m.occupied[:, -1].all()  # outer walls
