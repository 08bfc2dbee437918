"""The exported default robot as a user's mapping file, edited per test (shared by the mapping,
scaling and robot-check tests)."""

from __future__ import annotations

from pathlib import Path

import yaml


def edited_mapping(tmp_path: Path, exported: tuple[Path, Path], edit) -> str:
    """The mapping file of ``exported`` (``export_robot``'s ``(xml, mapping)``) with ``edit(data)``
    applied to its parsed YAML, written to ``tmp_path / "robot.yaml"``; returns its path."""
    xml, path = exported
    data = yaml.safe_load(path.read_text())
    data["mjcf"] = str(xml)
    edit(data)
    out = tmp_path / "robot.yaml"
    out.write_text(yaml.safe_dump(data))
    return str(out)
