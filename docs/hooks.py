"""MkDocs hook (mkdocs.yml ``hooks:``): the source tree of the name ``ctcgen`` for
mkdocstrings.

pyproject maps ``ctcgen`` onto generator/ and ``ctcgen.bindings`` onto bindings/
(package-dir), which an editable install resolves at import time but a search of the
source folders cannot see. Before the build, this writes ``build/api-src/ctcgen``: a
folder of links to generator/'s entries and to bindings/ and templates/, the layout of an
installed wheel, which mkdocs.yml's handler ``paths`` points at. ``CTCGEN_DOCS_API_SRC``
names another folder for it (the tests write only under their temporary folders).
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from mkdocs.plugins import event_priority

ROOT = Path(__file__).resolve().parent.parent


def source_tree() -> Path:
    """Write ``ctcgen`` anew into ``build/api-src`` (or ``CTCGEN_DOCS_API_SRC``) and return
    that folder."""
    source = Path(os.environ.get("CTCGEN_DOCS_API_SRC") or ROOT / "build" / "api-src")
    package = source / "ctcgen"
    if source.exists():
        shutil.rmtree(source)
    package.mkdir(parents=True)
    links = {p.name: p for p in (ROOT / "generator").iterdir() if p.name != "__pycache__"}
    links.update({"bindings": ROOT / "bindings", "templates": ROOT / "templates"})
    for name, target in sorted(links.items()):
        os.symlink(target, package / name)
    return source


@event_priority(100)  # before mkdocstrings reads its handlers' settings
def on_config(config: Any) -> Any:
    """Write the tree and point the Python handler of mkdocstrings at it."""
    source = source_tree()
    handlers = config["plugins"]["mkdocstrings"].config["handlers"]
    handlers.setdefault("python", {})["paths"] = [str(source)]
    return config
