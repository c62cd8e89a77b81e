"""Layers ↔ PNG: orientation, grey quantisation, colour maps, grid_map's image→layer semantics."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.errors import LogReadError, OutputError
from gridmap.grid_map import GridMap
from gridmap.io.images import (
    add_color_layer_from_image,
    add_layer_from_image,
    colormap_lut,
    grid_map_from_image,
    load_png_map,
    save_layer_png,
)


def _write_png(path: Path, array: np.ndarray) -> Path:
    Image.fromarray(array).save(path)
    return path


def test_hand_made_image_orientation(tmp_path: Path) -> None:
    """3 x 2 pixels: image up = +x, left = +y (grid_map's image_to_gridmap)."""
    pixels = np.array([[0, 51], [102, 153], [204, 255]], dtype=np.uint8)
    m = grid_map_from_image(_write_png(tmp_path / "a.png", pixels), 0.1, 0.0, 1.0)
    assert tuple(m.size) == (3, 2)
    np.testing.assert_allclose(m.length, (0.3, 0.2))
    # cell centres: x in {0.1, 0, -0.1} (top row = +x), y in {0.05, -0.05} (left = +y)
    assert m.at_position("elevation", (0.1, 0.05)) == pytest.approx(0.0)
    assert m.at_position("elevation", (0.1, -0.05)) == pytest.approx(0.2)
    assert m.at_position("elevation", (0.0, 0.05)) == pytest.approx(0.4)
    assert m.at_position("elevation", (-0.1, -0.05)) == pytest.approx(1.0)


def test_grey_range_position_and_alpha_threshold(tmp_path: Path) -> None:
    rgba = np.zeros((2, 2, 4), dtype=np.uint8)
    rgba[..., :3] = 255
    rgba[..., 3] = [[255, 127], [126, 0]]  # threshold = int(0.5 · 255) = 127, alpha < 127 → NaN
    m = grid_map_from_image(_write_png(tmp_path / "a.png", rgba), 0.5, -1.0, 3.0, (10.0, 20.0))
    np.testing.assert_allclose(m.position, (10.0, 20.0))
    values = m.get_unwrapped("elevation")
    assert values[0].tolist() == [3.0, 3.0]
    assert np.isnan(values[1]).all()


def test_colour_to_grey_uses_opencv_weights(tmp_path: Path) -> None:
    rgb = np.random.default_rng(2).integers(0, 256, (6, 5, 3)).astype(np.uint8)
    m = grid_map_from_image(_write_png(tmp_path / "c.png", rgb), 0.1, 0.0, 1.0)
    grey = cv2.cvtColor(np.ascontiguousarray(rgb[..., ::-1]), cv2.COLOR_BGR2GRAY)
    np.testing.assert_allclose(m.get_unwrapped("elevation"), grey / 255.0, atol=1e-6)


def test_color_layer_from_image(tmp_path: Path) -> None:
    rgba = np.array([[[255, 0, 0, 255], [0, 128, 255, 10]]], dtype=np.uint8)
    m = GridMap()
    m.set_geometry((0.1, 0.2), 0.1)
    add_color_layer_from_image(m, _write_png(tmp_path / "c.png", rgba), "color")
    bits = m.get_unwrapped("color").view(np.uint32)
    assert bits.tolist() == [[0xFF0000, 0x0080FF]]  # colour kept whatever the alpha, as grid_map


def test_add_layer_size_mismatch() -> None:
    m = GridMap()
    m.set_geometry((0.3, 0.3), 0.1)
    with pytest.raises(ValueError, match="does not match the map size"):
        add_layer_from_image(m, np.zeros((2, 3), dtype=np.uint8), "x")


def _terrain_like_map() -> GridMap:
    m = GridMap(["elevation", "color"])
    m.set_geometry((1.2, 0.9), 0.05, (3.0, -1.0))
    x, y = m.cell_positions()
    m["elevation"][:] = (np.sin(x * 3) + y).astype(np.float32)
    m["elevation"][2, 3] = np.nan
    m["color"][:] = pack_rgb(np.random.default_rng(4).integers(0, 256, (*m.size, 3)))
    m.frame_id = "odom"
    m.timestamp = 123
    m.move((3.13, -0.88))
    return m


@pytest.mark.parametrize(("mode", "levels"), [("grey16", 65535), ("grey8", 255)])
def test_grey_png_round_trip_within_quantisation(tmp_path: Path, mode: str, levels: int) -> None:
    m = _terrain_like_map()
    path = save_layer_png(m, "elevation", tmp_path / "e.png", mode=mode)
    with Image.open(path) as pil:
        pixels = np.asarray(pil)
        assert pixels.dtype == (np.uint16 if mode == "grey16" else np.uint8)
        assert pixels.shape == tuple(m.size)
    original = m.get_unwrapped("elevation")
    nan = np.isnan(original)
    assert (pixels[nan] == 0).all() and (pixels[~nan] >= 1).all()  # grey 0 reserved for NaN
    # image orientation: brightest pixel is the maximum cell (unwrapped order)
    assert np.unravel_index(np.argmax(pixels), pixels.shape) == np.unravel_index(
        np.nanargmax(original), original.shape
    )
    back = load_png_map(path)
    assert back.layers == ["elevation"] and back.frame_id == "odom" and back.timestamp == 123
    np.testing.assert_allclose(back.position, m.position)
    assert back.resolution == pytest.approx(m.resolution)
    restored = back.get_unwrapped("elevation")
    np.testing.assert_array_equal(np.isnan(restored), nan)
    step = (np.nanmax(original) - np.nanmin(original)) / (levels - 1)
    assert np.nanmax(np.abs(restored - original)) <= step / 2 + 1e-6


def test_grey_png_without_nan_uses_full_range(tmp_path: Path) -> None:
    m = GridMap(["h"])
    m.set_geometry((0.2, 0.1), 0.1)
    m.set_unwrapped("h", np.array([[1.0], [3.0]], dtype=np.float32))
    path = save_layer_png(m, "h", tmp_path / "h.png", mode="grey8")
    with Image.open(path) as pil:
        assert np.asarray(pil).tolist() == [[0], [255]]
        assert pil.info["gridmap:min"] == "1.0" and pil.info["gridmap:max"] == "3.0"
    np.testing.assert_array_equal(load_png_map(path).get_unwrapped("h"), [[1.0], [3.0]])


def test_colour_mapped_png(tmp_path: Path) -> None:
    m = _terrain_like_map()
    path = save_layer_png(m, "elevation", tmp_path / "c.png", mode="color", colormap="viridis")
    with Image.open(path) as pil:
        assert pil.mode == "RGBA"
        rgba = np.asarray(pil)
    original = m.get_unwrapped("elevation")
    assert (rgba[np.isnan(original), 3] == 0).all()
    assert (rgba[~np.isnan(original), 3] == 255).all()
    low = np.unravel_index(np.nanargmin(original), original.shape)
    high = np.unravel_index(np.nanargmax(original), original.shape)
    assert rgba[low][:3].tolist() == [68, 1, 84]  # viridis' first and last entries
    assert rgba[high][:3].tolist() == [253, 231, 37]
    assert colormap_lut("turbo")[0].tolist() == [48, 18, 59]


def test_rgb_png_of_colour_layer(tmp_path: Path) -> None:
    m = _terrain_like_map()
    path = save_layer_png(m, "color", tmp_path / "rgb.png", mode="rgb")
    with Image.open(path) as pil:
        rgba = np.asarray(pil)
    colours = m.get_unwrapped("color")
    finite = ~np.isnan(colours)
    np.testing.assert_array_equal(rgba[finite][:, :3], unpack_rgb(colours)[finite])
    assert (rgba[~finite, 3] == 0).all()


def test_png_refuses_to_overwrite(tmp_path: Path) -> None:
    m = _terrain_like_map()
    path = save_layer_png(m, "elevation", tmp_path / "e.png")
    before = path.read_bytes()
    m["elevation"][:] = 0.0
    with pytest.raises(OutputError, match="exists; pass --overwrite"):
        save_layer_png(m, "elevation", path)
    assert path.read_bytes() == before
    save_layer_png(m, "elevation", path, overwrite=True)
    assert path.read_bytes() != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.png"]  # no temporary left


def test_not_an_image(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_text("hello")
    with pytest.raises(LogReadError, match=r"bad\.png: not a readable image"):
        grid_map_from_image(bad, 0.1, 0.0, 1.0)
    with pytest.raises(ValueError, match="resolution"):
        grid_map_from_image(_write_png(tmp_path / "g.png", np.zeros((2, 2), np.uint8)), None, 0, 1)


def test_grid_map_terrain_png(shared_data: Path) -> None:
    path = shared_data / "real" / "grid_map_terrain.png"
    m = grid_map_from_image(path, 0.03, -0.5, 1.0, color_layer="color")
    with Image.open(path) as pil:
        rgba = np.asarray(pil.convert("RGBA"))
    assert tuple(m.size) == rgba.shape[:2] == (500, 500)
    np.testing.assert_allclose(m.length, (15.0, 15.0))
    values = m.get_unwrapped("elevation")
    transparent = rgba[..., 3] < 127
    np.testing.assert_array_equal(np.isnan(values), transparent)
    grey = cv2.cvtColor(np.ascontiguousarray(rgba[..., [2, 1, 0, 3]]), cv2.COLOR_BGRA2GRAY)
    np.testing.assert_allclose(
        values[~transparent], -0.5 + 1.5 * grey[~transparent] / 255.0, atol=1e-5
    )
    np.testing.assert_array_equal(unpack_rgb(m.get_unwrapped("color")), rgba[..., :3])
