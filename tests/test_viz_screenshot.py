"""A screenshot from the real (headless) Rerun viewer; skipped where it cannot start."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from gridmap.demos import simple
from gridmap.errors import OutputError
from gridmap.viz.screenshot import take_screenshot


@pytest.mark.slow
def test_viewer_screenshot_of_the_simple_demo(tmp_path):
    rrd = tmp_path / "simple.rrd"
    simple.run(rrd, duration=0.1)
    png = tmp_path / "shot.png"
    try:
        take_screenshot(rrd, png, settle=4.0, width=700)
    except OutputError as error:
        pytest.skip(f"no headless viewer here: {error}")
    image = np.asarray(Image.open(png).convert("RGB"))
    assert image.shape[1] == 700
    # The mesh is drawn in turbo colours: many strongly saturated pixels, unlike the dark UI.
    saturation = image.max(axis=2).astype(int) - image.min(axis=2)
    assert (saturation > 120).mean() > 0.05
    assert png.stat().st_size < 300_000


def test_screenshot_of_a_missing_recording_is_an_error(tmp_path):
    with pytest.raises(OutputError, match="no such recording"):
        take_screenshot(tmp_path / "none.rrd", tmp_path / "x.png")
