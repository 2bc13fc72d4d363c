"""Locate the shipped data folders (models/, scenarios/) from any working directory.

In a source checkout or an editable install they sit at the repository root, beside the
``wmr_mj`` package; a built wheel carries them inside the package as ``wmr_mj/_data/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """Return the folder ``name`` ("models" or "scenarios") of the installed project.

    Raises
    ------
    FileNotFoundError
        If neither the wheel layout nor the source layout holds it.
    """
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"wmr_mj: data folder {name!r} not found beside {_PACKAGE}")


def model_path(filename: str = "scene.xml") -> Path:
    """Path of a shipped MJCF file (default: the scene, which includes the robot)."""
    return data_dir("models") / filename


def scenario_dir() -> Path:
    """Folder of the shipped scenario files."""
    return data_dir("scenarios")
