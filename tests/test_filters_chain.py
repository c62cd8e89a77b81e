"""Filter chains from grid_map_filters' YAML layouts, configuration errors raised before any
data, run-time failures, a third-party plugin found through faked distribution metadata, the
grid_map_demos chain and the ``gridmap filters`` command."""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gridmap import GridMap
from gridmap.errors import FilterError
from gridmap.filters import FilterChain, available_filters, load_filter_class

REPO = Path(__file__).resolve().parent.parent
DEMO = REPO / "docs" / "examples" / "filters_demo.yaml"
DEMO_ROS2 = REPO / "docs" / "examples" / "filters_demo_ros2.yaml"

ROS1 = """
grid_map_filters:
  - name: smooth
    type: gridMapFilters/MeanInRadiusFilter
    params: {input_layer: elevation, output_layer: smooth, radius: 0.2}
  - name: slope_like
    type: MathExpression
    params: {expression: "abs(elevation - smooth)", output_layer: diff}
"""

ROS2 = """
my_node:
  ros__parameters:
    filters:
      filter2:
        name: slope_like
        type: gridMapFilters/MathExpressionFilter
        params: {expression: "abs(elevation - smooth)", output_layer: diff}
      filter1:
        name: smooth
        type: MeanInRadiusFilter
        params: {input_layer: elevation, output_layer: smooth, radius: 0.2}
"""


def terrain(size=(60, 50), resolution=0.02, holes=0.1, seed=0) -> GridMap:
    m = GridMap(["elevation"])
    m.set_geometry((size[0] * resolution, size[1] * resolution), resolution)
    x, y = m.cell_positions()
    rng = np.random.default_rng(seed)
    z = 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.1 * (x > 0.2) + rng.normal(0, 0.003, x.shape)
    z[rng.random(z.shape) < holes] = np.nan
    m.add("elevation", z)
    m.set_basic_layers(["elevation"])
    m.timestamp = 1_500_000_000_000_000_000
    return m


def write(tmp_path: Path, text: str, name: str = "chain.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


# ---------------------------------------------------------------------------------------
# layouts


@pytest.mark.parametrize("layout", [ROS1, ROS2], ids=["ros1", "ros2"])
def test_both_layouts_build_the_same_chain(tmp_path, layout):
    chain = FilterChain.from_yaml(write(tmp_path, layout))
    assert [f.name for f in chain] == ["smooth", "slope_like"]
    assert [f.type_name for f in chain] == ["MeanInRadiusFilter", "MathExpressionFilter"]
    m = terrain()
    out = chain.update(m)
    np.testing.assert_allclose(
        out["diff"], np.abs(m["elevation"] - out["smooth"]), atol=1e-6, equal_nan=True
    )
    assert m.layers == ["elevation"]  # the input map is untouched


def test_bare_list_and_key_selection(tmp_path):
    two = (
        ROS1
        + "\nother_chain:\n  - name: m\n    type: MockFilter\n    params: {processing_time: 0}\n"
    )
    path = write(tmp_path, two)
    with pytest.raises(FilterError, match="several filter chains"):
        FilterChain.from_yaml(path)
    assert len(FilterChain.from_yaml(path, key="other_chain")) == 1
    bare = write(tmp_path, "- {name: a, type: BufferNormalizerFilter}\n", "bare.yaml")
    assert [f.type_name for f in FilterChain.from_yaml(bare)] == ["BufferNormalizerFilter"]


def test_ros2_numbering_must_be_complete(tmp_path):
    text = ROS2.replace("filter2:", "filter3:")
    with pytest.raises(FilterError, match=r"filter1 … filter2 without gaps"):
        FilterChain.from_yaml(write(tmp_path, text))


# ---------------------------------------------------------------------------------------
# errors before any data


@pytest.mark.parametrize(
    ("replace", "pattern"),
    [
        (
            "MeanInRadiusFilter",
            r"'smooth'.*unknown filter type 'gridMapFilters/MeanInRadiusFiltr'"
            r".*did you mean MeanInRadiusFilter",
        ),
        (
            "radius: 0.2",
            r"'smooth' \(MeanInRadiusFilter\): unknown parameter 'raduis'; did you "
            r"mean 'radius'.*valid parameters: input_layer, output_layer, radius",
        ),
        ("radius: 0.2}", r"'smooth' \(MeanInRadiusFilter\): missing parameter 'radius'"),
        ("0.2", r"parameter 'radius' = 'wide': expected a number \(type float\)"),
        ("abs(elevation - smooth)", r"'slope_like'.*'expression': unknown function 'abss'"),
    ],
)
def test_configuration_errors_name_filter_key_and_choices(tmp_path, replace, pattern):
    broken = {
        "MeanInRadiusFilter": ROS1.replace("MeanInRadiusFilter", "MeanInRadiusFiltr"),
        "radius: 0.2": ROS1.replace("radius: 0.2", "raduis: 0.2"),
        "radius: 0.2}": ROS1.replace(", radius: 0.2}", "}"),
        "0.2": ROS1.replace("0.2", "wide"),
        "abs(elevation - smooth)": ROS1.replace("abs(elevation", "abss(elevation"),
    }[replace]
    path = write(tmp_path, broken)
    with pytest.raises(FilterError, match=pattern) as info:
        FilterChain.from_yaml(path)
    assert str(path) in str(info.value)


def test_wrong_choice_and_bad_file(tmp_path):
    text = """
    grid_map_filters:
      - name: normals
        type: NormalVectorsFilter
        params: {input_layer: e, output_layers_prefix: n_, normal_vector_positive_axis: w}
    """
    with pytest.raises(
        FilterError, match=r"'normal_vector_positive_axis' = 'w': expected one of x"
    ):
        FilterChain.from_yaml(write(tmp_path, text))
    with pytest.raises(FilterError, match="cannot read"):
        FilterChain.from_yaml(tmp_path / "missing.yaml")
    with pytest.raises(FilterError, match="not valid YAML"):
        FilterChain.from_yaml(write(tmp_path, "a: [1,\n", "bad.yaml"))
    with pytest.raises(FilterError, match="no filter chain found"):
        FilterChain.from_yaml(write(tmp_path, "a: 1\n", "none.yaml"))


def test_missing_input_layer_is_reported_before_any_filter_runs(tmp_path):
    text = ROS1.replace("abs(elevation - smooth)", "abs(elevation - smoth)")
    chain = FilterChain.from_yaml(write(tmp_path, text))
    ran = []
    first = chain.filters[0]
    original = first.apply
    first.apply = lambda m: ran.append(1) or original(m)
    with pytest.raises(
        FilterError,
        match=r"'slope_like'.*input layer 'smoth'.*did you mean "
        r"'smooth'",
    ):
        chain.update(terrain())
    assert ran == []


def test_run_time_failure_names_filter_and_stamp(tmp_path):
    text = """
    grid_map_filters:
      - name: shape_mismatch
        type: MathExpressionFilter
        params: {expression: "elevation * elevation", output_layer: o}
    """
    chain = FilterChain.from_yaml(write(tmp_path, text))
    m = terrain()
    with pytest.raises(FilterError, match=r"'shape_mismatch'.*timestamp 1500000000000000000"):
        chain.update(m)
    unfiltered, error = chain.try_update(m)
    assert unfiltered is m
    assert isinstance(error, FilterError)


def test_filters_built_in_code_check_parameters():
    cls = load_filter_class("MeanInRadius")
    with pytest.raises(FilterError, match="must be >= 0"):
        cls(params={"input_layer": "a", "output_layer": "b", "radius": -1.0})
    f = cls("r", input_layer="a", output_layer="b", radius=1)
    assert f.params["radius"] == 1.0
    with pytest.raises(FilterError, match="expected true or false"):
        load_filter_class("MockFilter")(params={"processing_time": 1, "print_name": "yes"})
    with pytest.raises(FilterError, match="expected an integer"):
        load_filter_class("MockFilter")(params={"processing_time": 1.5})


# ---------------------------------------------------------------------------------------
# third-party plugins


PLUGIN_SOURCE = '''
from gridmap.filters import Filter, Parameter

class ScaleFilter(Filter):
    """Multiply a layer by a constant."""

    plugin_names = ("thirdParty/ScaleFilter",)
    parameters = (
        Parameter("input_layer", "str", doc="layer", role="input"),
        Parameter("output_layer", "str", doc="result", role="output"),
        Parameter("factor", "float", 2.0, doc="factor"),
    )

    def apply(self, grid_map):
        p = self.params
        grid_map.add(p["output_layer"], grid_map[p["input_layer"]] * p["factor"])
'''


@pytest.fixture
def third_party(tmp_path, monkeypatch):
    """An 'installed' outside distribution: a module and its dist-info on sys.path."""
    site = tmp_path / "site"
    (site / "scale_plugin").mkdir(parents=True)
    (site / "scale_plugin" / "__init__.py").write_text(PLUGIN_SOURCE)
    info = site / "scale_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: scale-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[gridmap.filters]\nScaleFilter = scale_plugin:ScaleFilter\n"
    )
    monkeypatch.syspath_prepend(str(site))
    yield
    sys.modules.pop("scale_plugin", None)


def test_third_party_plugin_runs_in_a_chain(tmp_path, third_party):
    entry = available_filters()["ScaleFilter"]
    assert entry.dist.name == "scale-plugin"
    text = """
    grid_map_filters:
      - name: double_height
        type: thirdParty/ScaleFilter
        params: {input_layer: elevation, output_layer: doubled, factor: 3.0}
    """
    m = terrain()
    out = FilterChain.from_yaml(write(tmp_path, text)).update(m)
    np.testing.assert_allclose(out["doubled"], 3.0 * m["elevation"], equal_nan=True)
    result = CliRunner().invoke(_cli(), ["filters", "ScaleFilter"])
    assert result.exit_code == 0, result.output
    assert "ScaleFilter (thirdParty/ScaleFilter) [scale-plugin]" in result.output
    assert "factor: float = 2.0" in result.output


def test_without_the_plugin_the_type_is_unknown(tmp_path):
    with pytest.raises(FilterError, match="unknown filter type 'thirdParty/ScaleFilter'"):
        load_filter_class("thirdParty/ScaleFilter")


# ---------------------------------------------------------------------------------------
# the grid_map_demos chain


def test_demo_chain_runs_from_its_yaml():
    chain = FilterChain.from_yaml(DEMO)
    assert [f.type_name for f in chain][:3] == [
        "InpaintFilter",
        "MeanInRadiusFilter",
        "NormalVectorsFilter",
    ]
    m = terrain(size=(80, 60), resolution=0.01)
    out = chain.update(m)
    for layer in (
        "elevation_inpainted",
        "elevation_smooth",
        "normal_vectors_z",
        "slope",
        "roughness",
        "edges",
        "edges_kernel",
        "traversability",
        "normal_color",
    ):
        assert layer in out.layers
    assert np.isfinite(out["elevation_inpainted"]).all()
    trav = out["traversability"]
    assert np.nanmin(trav) >= 0.0 and np.nanmax(trav) <= 1.0
    expected = 0.5 * (1 - out["slope"] / 0.6) + 0.5 * (1 - out["roughness"] / 0.1)
    np.testing.assert_allclose(trav, np.clip(expected, 0, 1), atol=1e-5)
    np.testing.assert_allclose(out["slope"], np.arccos(out["normal_vectors_z"]), atol=1e-5)


def test_demo_chain_ros2_layout_gives_the_same_layers():
    ros1 = FilterChain.from_yaml(DEMO).update(terrain())
    ros2 = FilterChain.from_yaml(DEMO_ROS2).update(terrain())
    assert ros1.layers == ros2.layers
    for layer in ros1.layers:
        np.testing.assert_array_equal(ros1[layer], ros2[layer])


# ---------------------------------------------------------------------------------------
# CLI


def _cli():
    from gridmap_cli.main import cli

    return cli


def test_cli_lists_every_filter_with_parameters():
    result = CliRunner().invoke(_cli(), ["filters"])
    assert result.exit_code == 0, result.output
    for name in available_filters():
        assert name in result.output
    assert "radius: float = required" in result.output
    assert "blend_mode: str = 'normal' -- one of normal/hard_light/soft_light" in result.output


def test_cli_reports_bad_chain_in_one_line(tmp_path):
    path = write(tmp_path, ROS1.replace("radius: 0.2", "raduis: 0.2"))
    result = CliRunner().invoke(_cli(), ["filters", "--check", str(path)])
    assert result.exit_code == 1
    assert "Traceback" not in result.output
    assert "unknown parameter 'raduis'" in result.output


# ---------------------------------------------------------------------------------------
# more error paths


def test_missing_layer_message_names_the_parameter(tmp_path):
    text = """
    grid_map_filters:
      - name: smooth
        type: MeanInRadiusFilter
        params: {input_layer: elevation_raw, output_layer: s, radius: 0.1}
    """
    with pytest.raises(
        FilterError,
        match=r"'smooth'.*parameter 'input_layer': input layer "
        r"'elevation_raw' is not in the map; did you mean 'elevation'",
    ):
        FilterChain.from_yaml(write(tmp_path, text)).update(terrain())
    normals = """
    grid_map_filters:
      - name: colours
        type: NormalColorMapFilter
        params: {input_layers_prefix: normal_, output_layer: c}
    """
    with pytest.raises(
        FilterError,
        match=r"parameter 'input_layers_prefix': input layer "
        r"'normal_x'",
    ):
        FilterChain.from_yaml(write(tmp_path, normals, "n.yaml")).update(terrain())


def test_layers_made_by_earlier_filters_count_and_deleted_ones_do_not(tmp_path):
    text = """
    grid_map_filters:
      - {name: copy, type: DuplicationFilter, params: {input_layer: elevation, output_layer: e2}}
      - {name: drop, type: DeletionFilter, params: {layers: [elevation]}}
      - {name: use, type: MathExpressionFilter, params: {expression: "e2 + elevation",
                                                         output_layer: o}}
    """
    chain = FilterChain.from_yaml(write(tmp_path, text))
    with pytest.raises(
        FilterError,
        match=r"'use'.*parameter 'expression': input layer "
        r"'elevation'",
    ):
        chain.update(terrain())
    fixed = FilterChain.from_yaml(
        write(tmp_path, text.replace("e2 + elevation", "e2 * 2"), "ok.yaml")
    )
    assert fixed.check_layers(["elevation"]) == ["e2", "o"]
    out = fixed.update(terrain())
    assert out.layers == ["e2", "o"]


@pytest.fixture
def fake_entry_points(monkeypatch):
    """Extra entry points through a monkeypatched importlib.metadata.entry_points."""
    from importlib import metadata

    real = metadata.entry_points

    def install(*extra: tuple[str, str]):
        def entry_points(**kwargs):
            found = list(real(**kwargs))
            if kwargs.get("group") == "gridmap.filters":
                found += [metadata.EntryPoint(n, v, "gridmap.filters") for n, v in extra]
            return found

        monkeypatch.setattr(metadata, "entry_points", entry_points)

    return install


def test_broken_and_foreign_plugins_are_reported(fake_entry_points):
    fake_entry_points(
        ("BrokenFilter", "no_such_module_xyz:BrokenFilter"),
        ("NotAFilter", "math:sqrt"),
        ("MeanInRadiusFilter", "math:sqrt"),
    )  # a duplicate name: first one wins
    with pytest.raises(
        FilterError,
        match=r"'BrokenFilter'.*cannot be loaded: "
        r"ModuleNotFoundError",
    ):
        load_filter_class("BrokenFilter")
    with pytest.raises(FilterError, match=r"not a gridmap\.filters\.Filter subclass"):
        load_filter_class("NotAFilter")
    assert load_filter_class("MeanInRadiusFilter").__module__ == "gridmap_plugins.radius"
    result = CliRunner().invoke(_cli(), ["filters"])
    assert result.exit_code == 1
    assert "MeanInRadiusFilter (gridMapFilters/MeanInRadiusFilter)" in result.output
    assert "BrokenFilter  (cannot be loaded)" in result.output
    assert "2 filter plugin(s) cannot be loaded" in result.output


def test_filter_without_apply_fails_at_run_time_with_its_name():
    from gridmap.filters import Filter

    class Lazy(Filter):
        """Does nothing."""

    with pytest.raises(
        FilterError,
        match=r"filter 'lazy' \(Lazy\) failed on the map at "
        r"timestamp 1500000000000000000 ns: NotImplementedError",
    ):
        Lazy("lazy").update(terrain())


def test_update_in_place_on_request(tmp_path):
    chain = FilterChain.from_yaml(write(tmp_path, ROS1))
    m = terrain()
    out = chain.update(m, copy=False)
    assert out is m
    assert m.layers == ["elevation", "smooth", "diff"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "grid_map_filters:\n  - {name: a, type: MockFilter, params: {processing_time: 0}}\n"
            "  - {name: a, type: MockFilter, params: {processing_time: 0}}\n",
            "two filters are named 'a'",
        ),
        (
            "grid_map_filters:\n  - {name: a, type: MockFilter, params: [1, 2]}\n",
            "'params' must be a mapping",
        ),
        ("grid_map_filters:\n  - {name: a, type: MockFilter, prams: {}}\n", "unknown key 'prams'"),
        ("grid_map_filters:\n  - {name: 3, type: MockFilter}\n", "'name' must be a string"),
        ("grid_map_filters:\n  - {name: a, type: 7}\n", "filter type must be a non-empty string"),
        ("[1, 2]\n", "filter #1 must be a mapping"),
        ("", "the filter chain file is empty"),
    ],
)
def test_malformed_entries(tmp_path, text, message):
    with pytest.raises(FilterError, match=re.escape(message)):
        FilterChain.from_yaml(write(tmp_path, text))


def test_ros2_chain_selected_by_node_and_chain_key(tmp_path):
    text = (
        ROS2 + "\nother_node:\n  ros__parameters:\n    filters:\n      filter1:\n"
        "        {name: m, type: MockFilter, params: {processing_time: 0}}\n"
    )
    path = write(tmp_path, text)
    assert [f.name for f in FilterChain.from_yaml(path, key="my_node/filters")] == [
        "smooth",
        "slope_like",
    ]
    assert len(FilterChain.from_yaml(path, key="other_node/filters")) == 1
    with pytest.raises(FilterError, match=r"no filter chain under 'x'.*my_node/filters"):
        FilterChain.from_yaml(path, key="x")


def test_expected_layers_are_checked_at_construction(tmp_path):
    path = write(tmp_path, ROS1)
    assert len(FilterChain.from_yaml(path, layers=["elevation", "variance"])) == 2
    with pytest.raises(FilterError, match=r"'smooth'.*input layer 'elevation' is not in the map"):
        FilterChain.from_yaml(path, layers=["height"])


def test_traversability_example_chain():
    chain = FilterChain.from_yaml(
        REPO / "docs" / "examples" / "traversability.yaml", layers=["elevation"]
    )
    m = terrain(size=(70, 60), resolution=0.02)
    out = chain.update(m)
    trav = out["traversability"]
    finite = np.isfinite(trav)
    assert finite.mean() > 0.8
    assert trav[finite].min() >= 0.0 and trav[finite].max() <= 1.0
    steps = out["step_height"] >= 0.12
    assert steps.any() and (~steps).any()
    np.testing.assert_array_equal(out["step_distance"][steps] <= 0, True)
    np.testing.assert_array_equal(trav[steps & finite], 0.0)


def test_chain_reports_its_packed_colour_layers():
    chain = FilterChain.from_yaml(DEMO)
    assert chain.color_layers() == ["normal_color"]
    example = FilterChain.from_yaml(REPO / "docs" / "examples" / "traversability.yaml")
    assert example.color_layers() == ["shading"]
