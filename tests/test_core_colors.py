"""Packed colours: 0xRRGGBB in a float32's bit pattern (grid_map / PCL ``rgb``)."""

from __future__ import annotations

import numpy as np

from gridmap.colors import pack_rgb, unpack_rgb


def test_pack_puts_red_green_blue_into_the_low_three_bytes():
    packed = pack_rgb([[255, 128, 1], [0, 0, 0]])
    assert packed.dtype == np.float32
    assert packed.view(np.uint32).tolist() == [0xFF8001, 0]


def test_unpack_reads_float_values_and_uint32_bits_alike():
    bits = np.array([0x0A141E, 0xFFFFFF], dtype=np.uint32)
    expected = [[10, 20, 30], [255, 255, 255]]
    assert unpack_rgb(bits).tolist() == expected
    assert unpack_rgb(bits.view(np.float32)).tolist() == expected


def test_empty_cells_unpack_to_black():
    assert unpack_rgb(np.array([np.nan], dtype=np.float32)).tolist() == [[0, 0, 0]]


def test_round_trip_of_every_channel_value_and_shape():
    rgb = np.random.default_rng(0).integers(0, 256, size=(4, 5, 3))
    rgb[0, 0] = (0, 1, 255)
    np.testing.assert_array_equal(unpack_rgb(pack_rgb(rgb)), rgb)
    assert pack_rgb(np.array([1, 2, 3])).shape == ()


def test_color_layers_are_known_by_name():
    from gridmap.colors import is_color_layer

    for name in ("color", "RGB", "rgba", "colors", "normal_color", "terrain_rgb"):
        assert is_color_layer(name), name
    for name in ("elevation", "colorfulness", "variance", "color_weight"):
        assert not is_color_layer(name), name
