"""skyflock.jit: the compiled laws' cache follows every source that holds compiled code."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from skyflock import jit

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing


def _copy_package(tmp: Path) -> Path:
    root = Path(jit.__file__).resolve().parent
    dst = tmp / "skyflock"
    shutil.copytree(root, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_digest_changes_with_a_law_and_not_with_other_code(tmp_path: Path) -> None:
    """Editing a file with compiled functions (a law) changes the cache folder; editing one
    without (the command line) does not."""
    pkg = _copy_package(tmp_path)
    before = jit.source_digest(pkg)
    assert before == jit.source_digest(Path(jit.__file__).resolve().parent)
    cli = pkg / "cli" / "main.py"
    cli.write_text(cli.read_text() + "\n# a comment\n")
    assert jit.source_digest(pkg) == before
    law = pkg / "control" / "l1.py"
    law.write_text(law.read_text().replace("Gamma dt Proj", "Gamma  dt Proj", 1))
    assert jit.source_digest(pkg) != before


def test_cache_dir_is_under_numba_cache_dir(monkeypatch, tmp_path: Path) -> None:
    """NUMBA_CACHE_DIR, when set, is the base of the digest folder."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    got = jit.cache_dir()
    assert got.parent == tmp_path and got.name == f"numba-{jit.source_digest()}"
