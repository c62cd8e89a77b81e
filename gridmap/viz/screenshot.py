"""Screenshots of recordings from the real Rerun viewer, headless under Xvfb.

Needs ``xvfb-run`` and a Vulkan driver (Debian: ``apt-get install xvfb mesa-vulkan-drivers``)::

    python -m gridmap.viz.screenshot simple.rrd docs/images/simple_demo.png

The viewer renders at twice the window size on a HiDPI setting; the PNG is scaled to ``width``
pixels and palette-quantized so README images stay small.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from gridmap.errors import OutputError


def rerun_executable() -> str:
    """The ``rerun`` viewer next to this Python, else the one on PATH."""
    candidate = Path(sys.executable).with_name("rerun")
    if candidate.exists():
        return str(candidate)
    found = shutil.which("rerun")
    if found is None:
        raise OutputError("the rerun viewer executable is not installed (pip install rerun-sdk)")
    return found


def take_screenshot(
    rrd: str | Path,
    png: str | Path,
    *,
    window_size: tuple[int, int] = (1400, 800),
    width: int | None = 1400,
    colors: int | None = 256,
    timeout: float = 180.0,
) -> Path:
    """Open ``rrd`` in the viewer under Xvfb, save a screenshot to ``png`` and return its path."""
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        raise OutputError("xvfb-run is not installed (apt-get install xvfb mesa-vulkan-drivers)")
    png = Path(png)
    with tempfile.TemporaryDirectory() as folder:
        raw = Path(folder) / "raw.png"
        command = [
            xvfb,
            "-a",
            "-s",
            # Xvfb puts the pointer at the screen centre: a screen much larger than the window
            # keeps it off the window, so no hover highlight or tooltip shows in the shot.
            f"-screen 0 {window_size[0] * 5}x{window_size[1] * 5}x24",
            rerun_executable(),
            str(rrd),
            "--window-size",
            f"{window_size[0]}x{window_size[1]}",
            "--screenshot-to",
            str(raw),
        ]
        completed = subprocess.run(
            command, capture_output=True, text=True, timeout=timeout, check=False
        )
        if not raw.exists():
            tail = (completed.stderr or completed.stdout).strip().splitlines()[-3:]
            raise OutputError(f"{rrd}: the viewer wrote no screenshot: {' | '.join(tail)}")
        _shrink(raw, png, width, colors)
    return png


def _shrink(raw: Path, png: Path, width: int | None, colors: int | None) -> None:
    from PIL import Image

    image = Image.open(raw).convert("RGB")
    if width is not None and image.width > width:
        height = round(image.height * width / image.width)
        image = image.resize((width, height), Image.Resampling.LANCZOS)
    if colors is not None:
        image = image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=0)
    image.save(png, optimize=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: ``python -m gridmap.viz.screenshot IN.rrd OUT.png``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--window-size", default="1400x800", help="viewer window, e.g. 1400x800")
    parser.add_argument("--width", type=int, default=1400, help="width of the saved PNG")
    options = parser.parse_args(argv)
    size = tuple(int(v) for v in options.window_size.lower().split("x"))
    try:
        path = take_screenshot(
            options.rrd, options.png, window_size=(size[0], size[1]), width=options.width
        )
    except OutputError as error:
        parser.exit(1, f"error: {error}\n")
    sys.stdout.write(f"{path}: {path.stat().st_size // 1024} KB\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
