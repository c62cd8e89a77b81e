"""YAML parameter files: one-line errors naming the file, raised as the caller's error class."""

from __future__ import annotations

from pathlib import Path

import pytest

from gridmap.errors import ConfigError, FilterError
from gridmap.yaml_files import read_yaml


def test_reads_a_mapping(tmp_path: Path):
    path = tmp_path / "ok.yaml"
    path.write_text("resolution: 0.05\nsensor_processor:\n  type: laser\n")
    assert read_yaml(path, ConfigError, "config") == {
        "resolution": 0.05,
        "sensor_processor": {"type": "laser"},
    }


def test_a_syntax_error_is_one_line_with_file_line_and_column(tmp_path: Path):
    path = tmp_path / "bad.yaml"
    path.write_text("a: [1, 2\nb: 3\n")
    with pytest.raises(FilterError) as info:
        read_yaml(path, FilterError, "filter chain")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: not valid YAML at line 2, column 2: ")


def test_a_missing_file_names_what_it_should_have_been(tmp_path: Path):
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read mapping config \("):
        read_yaml(tmp_path / "missing.yaml", ConfigError, "mapping config")
