"""Screenshots of recordings from the real Rerun viewer, run headless.

The viewer is spawned with ``--headless`` through rerun's (experimental) ViewerClient, opens the
recording, is given a few seconds to load and render it, and saves a screenshot; no display is
needed, only a Vulkan driver (Debian: ``apt-get install mesa-vulkan-drivers``)::

    python -m gridmap.viz.screenshot simple.rrd docs/images/simple_demo.png

The PNG is scaled to ``width`` pixels and palette-quantized so README images stay small.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import sys
import tempfile
import time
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


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def take_screenshot(
    rrd: str | Path,
    png: str | Path,
    *,
    settle: float = 8.0,
    width: int | None = 1400,
    colors: int | None = 256,
) -> Path:
    """Open ``rrd`` in a headless viewer, wait ``settle`` s, save a screenshot to ``png``."""
    from rerun.experimental import ViewerClient

    rrd, png = Path(rrd).resolve(), Path(png)
    if not rrd.is_file():
        raise OutputError(f"{rrd}: no such recording")
    with tempfile.TemporaryDirectory() as folder:
        raw = Path(folder) / "raw.png"
        try:
            client = ViewerClient.spawn(
                headless=True,
                port=_free_port(),
                executable_path=rerun_executable(),
                hide_welcome_screen=True,
            )
        except Exception as error:  # the viewer reports a missing GPU stack in many ways
            raise OutputError(f"cannot start a headless rerun viewer: {error}") from None
        try:
            client.open([str(rrd)])
            time.sleep(settle)  # loading and the first frames with every chunk take a while
            client.save_screenshot(str(raw))
        finally:
            client.quit()
        if not raw.exists():
            raise OutputError(f"{rrd}: the viewer wrote no screenshot")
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
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("rrd")
    parser.add_argument("png")
    parser.add_argument("--settle", type=float, default=8.0, help="seconds to let it render")
    parser.add_argument("--width", type=int, default=1400, help="width of the saved PNG")
    options = parser.parse_args(argv)
    try:
        path = take_screenshot(options.rrd, options.png, settle=options.settle, width=options.width)
    except OutputError as error:
        parser.exit(1, f"error: {error}\n")
    sys.stdout.write(f"{path}: {path.stat().st_size // 1024} KB\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
