"""Filter chains inside ``gridmap replay`` on the bundled sample walk: filtered layers reach the
outputs, and a filter that fails on the data is reported while the unfiltered map is kept."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from gridmap_cli.main import cli

CHAIN = """
grid_map_filters:
  - name: smooth
    type: gridMapFilters/MeanInRadiusFilter
    params: {input_layer: elevation, output_layer: elevation_smooth, radius: 0.09}
  - name: normals
    type: gridMapFilters/NormalVectorsFilter
    params: {input_layer: elevation_smooth, output_layers_prefix: normal_, radius: 0.1,
             normal_vector_positive_axis: z}
  - name: slope
    type: gridMapFilters/MathExpressionFilter
    params: {expression: acos(normal_z), output_layer: slope}
"""


def replay(tmp_path, chain: str):
    path = tmp_path / "chain.yaml"
    path.write_text(textwrap.dedent(chain))
    out = tmp_path / "png"
    args = ["replay", "--filters", str(path), "--png", str(out), "--end", "3"]
    result = CliRunner().invoke(cli, args)
    return result, out


@pytest.mark.slow
def test_replay_writes_filtered_layers(tmp_path, sample_logs):
    if not (sample_logs / "sample_walk.bag").exists():
        pytest.skip("sample log missing")
    result, out = replay(tmp_path, CHAIN)
    assert result.exit_code == 0, result.output
    assert "filter chain failed" not in result.output
    for layer in ("elevation_smooth", "normal_z", "slope"):
        assert (out / f"{layer}.png").exists(), sorted(p.name for p in out.iterdir())
    slope = np.asarray(Image.open(out / "slope_grey16.png"))
    assert slope.std() > 0  # a real terrain, not a constant image


@pytest.mark.slow
def test_replay_keeps_unfiltered_map_when_a_filter_fails(tmp_path, sample_logs):
    if not (sample_logs / "sample_walk.bag").exists():
        pytest.skip("sample log missing")
    broken = (
        CHAIN
        + """
  - name: not_square
    type: MathExpressionFilter
    params: {expression: "slope * slope", output_layer: nope}
"""
    )
    result, out = replay(tmp_path, broken)
    assert result.exit_code == 0, result.output
    assert "filter 'not_square' (MathExpressionFilter)" in result.output
    assert "map timestamp" in result.output
    names = {p.name for p in out.iterdir()}
    assert "elevation.png" in names
    assert "slope.png" not in names  # the whole chain's result is dropped, not half of it


def test_replay_rejects_a_bad_chain_before_reading_the_log(tmp_path):
    result, _ = replay(tmp_path, CHAIN.replace("radius: 0.09", "radius: wide"))
    assert result.exit_code == 1
    assert "parameter 'radius' = 'wide': expected a number" in result.output
    assert "Traceback" not in result.output
