"""Reading YAML parameter files (mapping configs, filter chains, visualizations).

Every problem becomes one line naming the file, raised as the caller's error class: PyYAML's own
messages span several lines with a caret drawing, which the CLI would print as they are.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from gridmap.errors import GridMapError


def read_yaml(path: Path | str, error: type[GridMapError], what: str) -> Any:
    """The parsed contents of ``path``; ``error`` naming the file and ``what`` it is on failure."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as problem:
        raise error(f"{path}: cannot read {what} ({problem.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as problem:
        mark = getattr(problem, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        lines = str(problem).strip().splitlines()
        reason = getattr(problem, "problem", None) or (lines[0] if lines else "invalid YAML")
        raise error(f"{path}: not valid YAML{where}: {reason}") from None
