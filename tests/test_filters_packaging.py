"""pyproject.toml lists its packages explicitly (plugins/ installs as gridmap_plugins, which
automatic discovery cannot map): every package folder must be listed, and every built-in filter
registered in the entry-point group."""

from __future__ import annotations

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
REPO = Path(__file__).resolve().parent.parent


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_every_package_folder_is_listed():
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = set()
    for top in ("gridmap", "gridmap_cli"):
        for init in (REPO / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(REPO).parts))
    found.add("gridmap_plugins")
    missing = sorted(found - listed)
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {missing}"


def test_every_built_in_filter_is_registered():
    import importlib
    import inspect

    from gridmap.filters import Filter

    registered = _pyproject()["project"]["entry-points"]["gridmap.filters"]
    for module_file in (REPO / "plugins").glob("*.py"):
        if module_file.name.startswith("_"):
            continue
        module = importlib.import_module(f"gridmap_plugins.{module_file.stem}")
        for name, obj in vars(module).items():
            if name.startswith("_") or not inspect.isclass(obj) or obj is Filter:
                continue
            if issubclass(obj, Filter) and obj.__module__ == module.__name__:
                assert registered.get(name) == f"gridmap_plugins.{module_file.stem}:{name}"
