"""The scenario field reference of the built-in types, generated from the schema and shipped with the package.

``definition.reference_table()`` walks the schema's dataclasses, whose settings live beside the
controllers and import numpy and scipy (0.4 s before the first line); ``wmr-mj schema`` prints
``REFERENCE_FILE`` instead, unless an installed package registers controller types (entry points of
``ENTRY_POINT_GROUP``, whose fields only the live table knows). A test keeps the file equal to
``reference_table()`` (its message says how to regenerate it). Imports nothing of wmr_mj, numpy or scipy.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

ENTRY_POINT_GROUP = "wmr_mj.controllers"
REFERENCE_FILE = Path(__file__).with_name("reference.md")


def shipped_table() -> str | None:
    """The shipped Markdown field reference, or None when installed plug-ins add fields it lacks."""
    if importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        return None
    return REFERENCE_FILE.read_text(encoding="utf-8").removesuffix("\n")
