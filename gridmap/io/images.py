"""Grid map layers as PNG images and images as grid map layers.

Orientation follows grid_map's OpenCV converter: image row r is the r-th cell from the map's
+x edge and image column c the c-th cell from its +y edge (image up = +x, left = +y), i.e. the
image is the layer in unwrapped order.

Writing (``save_layer_png``): 8- or 16-bit grey with the value range, layer name, resolution,
position and frame recorded in PNG text chunks (``gridmap:*``), so ``load_png_map`` restores the
values to within half a grey step; or a colour-mapped RGBA picture (viridis or turbo) with empty
cells transparent. Reading any other image (``add_layer_from_image``,
``add_color_layer_from_image``, ``grid_map_from_image``) uses grid_map's addLayerFromImage /
addColorLayerFromImage semantics: black → lower value, white → upper value, colour images to grey
with OpenCV's BGR2GRAY weights, pixels with alpha below the threshold → NaN.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from gridmap.colors import pack_rgb, unpack_rgb
from gridmap.errors import LogReadError, OutputError
from gridmap.io.writer import atomic_output

if TYPE_CHECKING:
    from PIL import Image as PILImage

    from gridmap.grid_map import GridMap

logger = logging.getLogger(__name__)

#: File suffixes the CLI treats as images (read through Pillow) rather than logs.
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"})

ImageMode = Literal["grey8", "grey16", "color", "rgb"]
#: grey16/grey8: values as grey levels; color: values through a colormap; rgb: the packed
#: colours of a colour layer (``color``) as they are.
IMAGE_MODES: tuple[str, ...] = ("grey16", "grey8", "color", "rgb")

# 256-entry RGB lookup tables (sampled from OpenCV's COLORMAP_VIRIDIS / COLORMAP_TURBO, which
# reproduce matplotlib's viridis and Google's turbo), 3 bytes per entry as hex.
_VIRIDIS = (
    "44015444025645045745055946075a46085c460a5d460b5e470d60470e61471063471164471365481467481668"
    "48176948186a481a6c481b6d481c6e481d6f481f70482071482173482374482475482576482677482878482979"
    "472a7a472c7a472d7b472e7c472f7d46307e46327e46337f463480453581453781453882443983443a83443b84"
    "433d84433e85423f854240864241864142874144874045884046883f47883f48893e49893e4a893e4c8a3d4d8a"
    "3d4e8a3c4f8a3c508b3b518b3b528b3a538b3a548c39558c39568c38588c38598c375a8c375b8d365c8d365d8d"
    "355e8d355f8d34608d34618d33628d33638d32648e32658e31668e31678e31688e30698e306a8e2f6b8e2f6c8e"
    "2e6d8e2e6e8e2e6f8e2d708e2d718e2c718e2c728e2c738e2b748e2b758e2a768e2a778e2a788e29798e297a8e"
    "297b8e287c8e287d8e277e8e277f8e27808e26818e26828e26828e25838e25848e25858e24868e24878e23888e"
    "23898e238a8d228b8d228c8d228d8d218e8d218f8d21908d21918c20928c20928c20938c1f948c1f958b1f968b"
    "1f978b1f988b1f998a1f9a8a1e9b8a1e9c891e9d891f9e891f9f881fa0881fa1881fa1871fa28720a38620a486"
    "21a58521a68522a78522a88423a98324aa8325ab8225ac8226ad8127ad8128ae8029af7f2ab07f2cb17e2db27d"
    "2eb37c2fb47c31b57b32b67a34b67935b77937b87838b9773aba763bbb753dbc743fbc7340bd7242be7144bf70"
    "46c06f48c16e4ac16d4cc26c4ec36b50c46a52c56954c56856c66758c7655ac8645cc8635ec96260ca6063cb5f"
    "65cb5e67cc5c69cd5b6ccd5a6ece5870cf5773d05675d05477d1537ad1517cd2507fd34e81d34d84d44b86d549"
    "89d5488bd6468ed64590d74393d74195d84098d83e9bd93c9dd93ba0da39a2da37a5db36a8db34aadc32addc30"
    "b0dd2fb2dd2db5de2bb8de29bade28bddf26c0df25c2df23c5e021c8e020cae11fcde11dd0e11cd2e21bd5e21a"
    "d8e219dae319dde318dfe318e2e418e5e419e7e419eae51aece51befe51cf1e51df4e61ef6e620f8e621fbe723"
    "fde725"
)
_TURBO = (
    "30123b32154333184a341b51351e5836215f37246638276d392a733a2d793b2f803c32863d358b3e38913f3b97"
    "3f3e9c4040a24143a74146ac4249b1424bb5434eba4451bf4454c34456c74559cb455ccf455ed34661d64664da"
    "4666dd4669e0466be3476ee64771e94773eb4776ee4778f0477bf2467df44680f64682f84685fa4687fb458afc"
    "458cfd448ffe4391fe4294ff4196ff4099ff3e9bfe3d9efe3ba0fd3aa3fc38a5fb37a8fa35abf833adf731aff5"
    "2fb2f42eb4f22cb7f02ab9ee28bceb27bee925c0e723c3e422c5e220c7df1fc9dd1ecbda1ccdd81bd0d51ad2d2"
    "1ad4d019d5cd18d7ca18d9c818dbc518ddc218dec018e0bd19e2bb19e3b91ae4b61ce6b41de7b21fe9af20eaac"
    "22ebaa25eca727eea42aefa12cf09e2ff19b32f29835f39438f4913cf58e3ff68a43f78746f8844af8804ef97d"
    "52fa7a55fa7659fb735dfc6f61fc6c65fd6969fd666dfe6271fe5f75fe5c79fe597dff5680ff5384ff5188ff4e"
    "8bff4b8fff4992ff4796fe4499fe429cfe409ffd3fa1fd3da4fc3ca7fc3aa9fb39acfb38affa37b1f936b4f836"
    "b7f735b9f635bcf534bef434c1f334c3f134c6f034c8ef34cbed34cdec34d0ea34d2e935d4e735d7e535d9e436"
    "dbe236dde037dfdf37e1dd37e3db38e5d938e7d739e9d539ebd339ecd13aeecf3aefcd3af1cb3af2c93af4c73a"
    "f5c53af6c33af7c13af8be39f9bc39faba39fbb838fbb637fcb336fcb136fdae35fdac34fea933fea732fea431"
    "fea130fe9e2ffe9b2dfe992cfe962bfe932afe9029fd8d27fd8a26fc8725fc8423fb8122fb7e21fa7b1ff9781e"
    "f9751df8721cf76f1af66c19f56918f46617f36315f26014f15d13f05b12ef5811ed5510ec530feb500eea4e0d"
    "e84b0ce7490ce5470be4450ae2430ae14109df3f08dd3d08dc3b07da3907d83706d63506d43305d23105d02f05"
    "ce2d04cc2b04ca2a04c82803c52603c32503c12302be2102bc2002b91e02b71d02b41b01b21a01af1801ac1701"
    "a91601a71401a41301a112019e10019b0f01980e01950d01920b018e0a018b09028808028507028106027e0502"
    "7a0403"
)

COLORMAPS: dict[str, str] = {"viridis": _VIRIDIS, "turbo": _TURBO}

# OpenCV's fixed-point BGR2GRAY weights (R, G, B) with a 15-bit shift, used for 8 and 16 bits.
_GREY_WEIGHTS = (9798, 19235, 3735)
_GREY_SHIFT = 15

_TEXT_PREFIX = "gridmap:"


def colormap_lut(name: str = "viridis") -> np.ndarray:
    """The (256, 3) uint8 RGB lookup table of colormap ``name`` (``viridis`` or ``turbo``)."""
    try:
        table = COLORMAPS[name]
    except KeyError:
        raise ValueError(f"unknown colormap {name!r}; choose {', '.join(COLORMAPS)}") from None
    return np.frombuffer(bytes.fromhex(table), dtype=np.uint8).reshape(256, 3)


def finite_range(values: np.ndarray) -> tuple[float, float]:
    """(min, max) of the finite values, (0, 0) when there are none (minCoeffOfFinites)."""
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return 0.0, 0.0
    return float(finite.min()), float(finite.max())


def normalize(values: np.ndarray, lower: float, upper: float) -> np.ndarray:
    """``(values - lower) / (upper - lower)`` clamped to [0, 1] in float64; NaN stays NaN.

    A degenerate range (upper <= lower) maps every finite value to 0.
    """
    values = np.asarray(values, dtype=np.float64)
    span = upper - lower
    if not span > 0:
        return np.where(np.isfinite(values), 0.0, np.nan)
    with np.errstate(invalid="ignore"):
        return np.clip((values - lower) / span, 0.0, 1.0)


def apply_colormap(
    values: np.ndarray, lower: float, upper: float, colormap: str = "viridis"
) -> np.ndarray:
    """Map ``values`` to RGBA uint8 (shape ``values.shape + (4,)``); non-finite → transparent."""
    lut = colormap_lut(colormap)
    t = normalize(values, lower, upper)
    finite = np.isfinite(t)
    index = np.rint(np.where(finite, t, 0.0) * 255.0).astype(np.intp)
    rgba = np.zeros((*t.shape, 4), dtype=np.uint8)
    rgba[..., :3] = lut[index]
    rgba[..., 3] = np.where(finite, 255, 0).astype(np.uint8)
    rgba[~finite, :3] = 0
    return rgba


# -- layer → image ------------------------------------------------------------------------


@dataclass
class LayerImage:
    """A layer rendered as an image, with the metadata written into the PNG's text chunks."""

    pixels: np.ndarray  # (rows, cols) uint8/uint16 grey, or (rows, cols, 4) uint8 RGBA
    mode: str
    lower: float
    upper: float
    nodata: int | None = None  # grey value standing for NaN (also the PNG's tRNS colour)
    text: dict[str, str] = field(default_factory=dict)


def layer_to_image(
    grid_map: GridMap,
    layer: str,
    *,
    mode: ImageMode | str = "grey16",
    lower: float | None = None,
    upper: float | None = None,
    colormap: str = "viridis",
) -> LayerImage:
    """Render ``layer`` of ``grid_map`` as image pixels (image up = +x, left = +y).

    ``lower``/``upper`` default to the finite range of the layer; values outside are clamped.
    Grey: value → ``round((v - lower) / (upper - lower) · max)``; when the layer has NaN cells,
    grey 0 is reserved for them (marked transparent through tRNS) and the values use
    1 … max. ``color``: RGBA through ``colormap``, NaN transparent.

    Raises:
        KeyError: no such layer.
        ValueError: unknown mode or colormap.
    """
    if mode not in IMAGE_MODES:
        raise ValueError(f"unknown image mode {mode!r}; choose {', '.join(IMAGE_MODES)}")
    values = np.asarray(grid_map.get_unwrapped(layer), dtype=np.float32)
    low, high = finite_range(values)
    lower = low if lower is None else float(lower)
    upper = high if upper is None else float(upper)
    text = {
        "layer": layer,
        "encoding": str(mode),
        "min": repr(lower),
        "max": repr(upper),
        "resolution": repr(float(grid_map.resolution)),
        "position": " ".join(repr(float(v)) for v in grid_map.position),
        "frame_id": str(grid_map.frame_id),
        "timestamp": str(int(grid_map.timestamp)),
    }
    if mode == "rgb":
        rgba = np.zeros((*values.shape, 4), dtype=np.uint8)
        rgba[..., :3] = unpack_rgb(values)
        rgba[..., 3] = np.where(np.isnan(values), 0, 255)
        for key in ("min", "max"):
            text.pop(key)
        return LayerImage(rgba, "rgb", 0.0, 0.0, None, text)
    if mode == "color":
        text["colormap"] = colormap
        return LayerImage(
            apply_colormap(values, lower, upper, colormap), "color", lower, upper, None, text
        )
    maxval = 255 if mode == "grey8" else 65535
    dtype = np.uint8 if mode == "grey8" else np.uint16
    t = normalize(values, lower, upper)
    finite = np.isfinite(t)
    nodata = 0 if not finite.all() else None
    offset = 0 if nodata is None else 1
    grey = offset + np.rint(np.where(finite, t, 0.0) * (maxval - offset))
    grey[~finite] = 0
    if nodata is not None:
        text["nodata"] = str(nodata)
    return LayerImage(grey.astype(dtype), str(mode), lower, upper, nodata, text)


def save_layer_png(
    grid_map: GridMap,
    layer: str,
    path: Path | str,
    *,
    mode: ImageMode | str = "grey16",
    lower: float | None = None,
    upper: float | None = None,
    colormap: str = "viridis",
    overwrite: bool = False,
) -> Path:
    """Write ``layer`` as a PNG (see :func:`layer_to_image`) atomically; returns the path.

    Raises:
        OutputError: the file exists without ``overwrite``, or cannot be written.
    """
    from PIL import Image, PngImagePlugin

    image = layer_to_image(grid_map, layer, mode=mode, lower=lower, upper=upper, colormap=colormap)
    info = PngImagePlugin.PngInfo()
    for key, value in image.text.items():
        info.add_text(_TEXT_PREFIX + key, value)
    pil = Image.fromarray(image.pixels)
    options: dict[str, object] = {"pnginfo": info, "compress_level": 3}  # fast, as small as 6
    if image.nodata is not None:
        options["transparency"] = image.nodata
    with atomic_output(path, overwrite) as tmp:
        try:
            pil.save(tmp, format="PNG", **options)
        except OSError as error:
            raise OutputError(f"{path}: cannot write PNG ({error})") from None
    return Path(path)


# -- image → layer ------------------------------------------------------------------------


@dataclass
class ImageData:
    """Pixels of an image file as grid_map's converter sees them."""

    grey: np.ndarray  # (rows, cols) int64 grey values
    maxval: int  # 255 or 65535
    alpha: np.ndarray | None  # (rows, cols) int64 or None
    rgb: np.ndarray | None  # (rows, cols, 3) int64 for colour images
    text: dict[str, str]  # gridmap:* text chunks, without the prefix
    path: Path | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the image."""
        return (int(self.grey.shape[0]), int(self.grey.shape[1]))


def _to_grey(rgb: np.ndarray) -> np.ndarray:
    r, g, b = (rgb[..., k].astype(np.int64) for k in range(3))
    wr, wg, wb = _GREY_WEIGHTS
    return (r * wr + g * wg + b * wb + (1 << (_GREY_SHIFT - 1))) >> _GREY_SHIFT


def image_data_from_array(array: np.ndarray, *, maxval: int | None = None) -> ImageData:
    """Wrap a (rows, cols) grey, (rows, cols, 3) RGB or (rows, cols, 4) RGBA array.

    ``maxval`` defaults to the largest value of the dtype (uint8 → 255, uint16 → 65535).
    """
    array = np.asarray(array)
    if maxval is None:
        if array.dtype == np.uint8:
            maxval = 255
        elif array.dtype == np.uint16:
            maxval = 65535
        else:
            raise ValueError(f"image dtype {array.dtype} is not uint8 or uint16")
    if array.ndim == 2:
        return ImageData(array.astype(np.int64), maxval, None, None, {})
    if array.ndim == 3 and array.shape[2] in (2, 3, 4):
        channels = array.shape[2]
        if channels == 2:
            return ImageData(
                array[..., 0].astype(np.int64), maxval, array[..., 1].astype(np.int64), None, {}
            )
        rgb = array[..., :3].astype(np.int64)
        alpha = array[..., 3].astype(np.int64) if channels == 4 else None
        return ImageData(_to_grey(rgb), maxval, alpha, rgb, {})
    raise ValueError(f"image array of shape {array.shape} is not grey, RGB or RGBA")


def read_image(path: Path | str) -> ImageData:
    """Read a PNG/JPEG/… file (8- or 16-bit grey, grey+alpha, RGB, RGBA, palette).

    Raises:
        LogReadError: the file is missing or not an image Pillow can decode.
    """
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as pil:
            pil.load()
            text = {
                key[len(_TEXT_PREFIX) :]: str(value)
                for key, value in pil.info.items()
                if isinstance(key, str) and key.startswith(_TEXT_PREFIX)
            }
            transparency = pil.info.get("transparency")
            data = _pixels_from_pil(pil, transparency)
    except FileNotFoundError:
        raise LogReadError(f"{path}: no such file") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as error:
        raise LogReadError(f"{path}: not a readable image ({error})") from None
    data.text = text
    data.path = path
    return data


def _pixels_from_pil(pil: PILImage.Image, transparency: object) -> ImageData:
    mode = pil.mode
    if mode in ("1", "P", "PA", "CMYK", "YCbCr", "LAB", "HSV", "RGBX", "RGBa", "La"):
        has_alpha = mode in ("PA", "RGBa", "La") or transparency is not None
        pil = pil.convert("RGBA" if has_alpha else "RGB")
        mode = pil.mode
        transparency = None
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        grey = np.asarray(pil).astype(np.int64)
        if mode == "I" and (grey.min() < 0 or grey.max() > 65535):
            raise OSError(f"32-bit integer image with values outside 0..65535 ({mode})")
        data = ImageData(grey, 65535, None, None, {})
        if isinstance(transparency, int):
            data.alpha = np.where(grey == transparency, 0, 65535)
        return data
    if mode == "F":
        raise OSError("floating-point images are not supported")
    array = np.asarray(pil)
    data = image_data_from_array(array, maxval=255)
    if mode == "L" and isinstance(transparency, int):
        data.alpha = np.where(data.grey == transparency, 0, 255)
    elif mode == "RGB" and isinstance(transparency, tuple) and data.rgb is not None:
        key = np.asarray(transparency[:3], dtype=np.int64)
        data.alpha = np.where((data.rgb == key).all(axis=-1), 0, 255)
    return data


def _check_size(grid_map: GridMap, image: ImageData) -> None:
    if tuple(int(v) for v in grid_map.size) != image.shape:
        where = f"{image.path}: " if image.path else ""
        raise ValueError(
            f"{where}image of {image.shape[0]}x{image.shape[1]} pixels does not match the map "
            f"size {int(grid_map.size[0])}x{int(grid_map.size[1])}"
        )


def _as_image_data(image: ImageData | np.ndarray | Path | str) -> ImageData:
    if isinstance(image, ImageData):
        return image
    if isinstance(image, (str, Path)):
        return read_image(image)
    return image_data_from_array(image)


def image_layer_values(
    image: ImageData, lower: float = 0.0, upper: float = 1.0, alpha_threshold: float = 0.5
) -> np.ndarray:
    """The float32 layer (unwrapped order) grid_map's addLayerFromImage makes of ``image``."""
    values = (
        np.float32(lower)
        + np.float32(upper - lower) * (image.grey.astype(np.float32) / np.float32(image.maxval))
    ).astype(np.float32)
    if image.alpha is not None:
        threshold = int(alpha_threshold * image.maxval)
        values[image.alpha < threshold] = np.nan
    return values


def add_layer_from_image(
    grid_map: GridMap,
    image: ImageData | np.ndarray | Path | str,
    layer: str,
    lower: float = 0.0,
    upper: float = 1.0,
    *,
    alpha_threshold: float = 0.5,
) -> None:
    """Add ``layer`` from an image as grid_map's addLayerFromImage does.

    Black → ``lower``, white (the dtype's max) → ``upper``, linear between; colour images are
    turned grey with OpenCV's BGR2GRAY weights; pixels whose alpha is below
    ``alpha_threshold · max`` become NaN. The image must have the map's size (rows along x).

    Raises:
        ValueError: the image size differs from the map size.
    """
    data = _as_image_data(image)
    _check_size(grid_map, data)
    grid_map.add(layer)
    grid_map.set_unwrapped(layer, image_layer_values(data, lower, upper, alpha_threshold))


def add_color_layer_from_image(
    grid_map: GridMap, image: ImageData | np.ndarray | Path | str, layer: str = "color"
) -> None:
    """Add a packed-RGB colour layer from a colour image (grid_map's addColorLayerFromImage).

    Every pixel gets its colour, whatever its alpha (as grid_map); 16-bit channels are scaled to
    8 bits. Grey images give grey colours.

    Raises:
        ValueError: the image size differs from the map size.
    """
    data = _as_image_data(image)
    _check_size(grid_map, data)
    rgb = data.rgb if data.rgb is not None else np.repeat(data.grey[..., None], 3, axis=-1)
    if data.maxval != 255:
        rgb = np.rint(rgb * (255.0 / data.maxval)).astype(np.int64)
    grid_map.add(layer)
    grid_map.set_unwrapped(layer, pack_rgb(rgb))


def _recorded_float(text: dict[str, str], key: str) -> float | None:
    try:
        return float(text[key]) if key in text else None
    except ValueError:
        return None


def grid_map_from_image(
    path: Path | str | ImageData | np.ndarray,
    resolution: float | None = None,
    min_height: float | None = None,
    max_height: float | None = None,
    position: tuple[float, float] | np.ndarray | None = None,
    *,
    layer: str | None = None,
    color_layer: str | None = None,
    alpha_threshold: float = 0.5,
    frame_id: str | None = None,
) -> GridMap:
    """Make a grid map from an image, as grid_map's image_to_gridmap demo does.

    The map has one cell per pixel (rows along x, length = rows · resolution by cols ·
    resolution), centred at ``position``. ``layer`` (default ``elevation``) gets black →
    ``min_height`` … white → ``max_height``, transparent pixels → NaN; ``color_layer`` (if
    given) the image's colours. A PNG written by :func:`save_layer_png` carries its layer name,
    value range, resolution, position and frame; those are used for arguments left as None, and
    the exact grey mapping of that file (with its reserved no-data grey) is undone.

    Raises:
        LogReadError: the image cannot be read.
        ValueError: resolution or the height range are missing (and not recorded) or invalid.
    """
    from gridmap.grid_map import GridMap

    data = _as_image_data(path)
    text = data.text
    source = f"{data.path}: " if data.path else ""
    resolution = resolution if resolution is not None else _recorded_float(text, "resolution")
    if resolution is None or not resolution > 0:
        raise ValueError(f"{source}a positive resolution is needed (--resolution)")
    recorded = "min" in text and "max" in text and text.get("encoding", "").startswith("grey")
    if min_height is None:
        min_height = _recorded_float(text, "min") if recorded else None
    if max_height is None:
        max_height = _recorded_float(text, "max") if recorded else None
    if min_height is None or max_height is None:
        raise ValueError(f"{source}the height range is needed (--min and --max)")
    if position is None:
        try:
            position = tuple(float(v) for v in text["position"].split())  # type: ignore[assignment]
        except (KeyError, ValueError):
            position = (0.0, 0.0)
    layer = layer or text.get("layer") or "elevation"
    rows, cols = data.shape
    grid_map = GridMap()
    grid_map.set_geometry((rows * resolution, cols * resolution), resolution, position)
    grid_map.frame_id = frame_id if frame_id is not None else text.get("frame_id", "map")
    if "timestamp" in text and text["timestamp"].isdigit():
        grid_map.timestamp = int(text["timestamp"])
    if recorded and "nodata" in text:
        values = _undo_recorded_grey(
            data, float(min_height), float(max_height), int(text["nodata"])
        )
        grid_map.add(layer)
        grid_map.set_unwrapped(layer, values)
    else:
        add_layer_from_image(
            grid_map, data, layer, min_height, max_height, alpha_threshold=alpha_threshold
        )
    if color_layer:
        add_color_layer_from_image(grid_map, data, color_layer)
    return grid_map


def _undo_recorded_grey(data: ImageData, lower: float, upper: float, nodata: int) -> np.ndarray:
    """Invert :func:`layer_to_image`'s grey mapping when grey ``nodata`` was reserved."""
    offset = 1
    t = (data.grey - offset).astype(np.float64) / float(data.maxval - offset)
    values = (lower + (upper - lower) * t).astype(np.float32)
    values[data.grey == nodata] = np.nan
    return values


def load_png_map(path: Path | str) -> GridMap:
    """Read a PNG written by :func:`save_layer_png` back into a one-layer grid map.

    Raises:
        LogReadError: not a readable image, or it lacks gridmap's recorded range.
    """
    data = read_image(path)
    if not data.text.get("encoding", "").startswith("grey"):
        raise LogReadError(f"{path}: not a grey PNG written by gridmap (no recorded value range)")
    return grid_map_from_image(data)
