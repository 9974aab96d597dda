"""pyproject.toml lists every Python package of the tree (a non-editable install would miss one it lacks)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    dirs = {name: ROOT / path for name, path in cfg["package-dir"].items()}
    found = set()
    for top, d in dirs.items():
        for init in d.rglob("__init__.py"):
            rel = init.parent.relative_to(d).parts
            found.add(".".join((top, *rel)))
    # nested package-dir entries also show up under their parent's folder scan only if nested on disk
    assert found == set(cfg["packages"]), sorted(found ^ set(cfg["packages"]))
