"""The scenes that ship with taichi_mps: ``python -m taichi_mps NAME`` runs one by name from any
directory, ``python -m taichi_mps --list`` lists them. Each is a scene file (``PARAMETERS`` and
``build(p)``, see ``taichi_mps/core/scene.py``) to read and copy as the start of one's own."""

import ast

from ..core.scene import bundled_scenes as bundled  # {name: path}; the loader resolves names with it

__all__ = ["bundled", "summary"]


def summary(path):
    """The first sentence of a scene file's docstring, on one line."""
    with open(path, encoding="utf-8") as f:
        doc = ast.get_docstring(ast.parse(f.read())) or ""
    first = " ".join(doc.strip().split("\n\n")[0].split())
    return first.split(". ")[0].rstrip(".")
