"""Shared pytest fixtures: the real corpus, the installed package, scratch folders."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _corpus_dir() -> tuple[Path, bool]:
    """The corpus folder and whether it was asked for explicitly (HP6GLUE_CORPUS)."""
    env = os.environ.get("HP6GLUE_CORPUS")
    if env:
        p = Path(env)
        return (p if p.is_absolute() else (ROOT / p)).resolve(), True
    return (ROOT.parent / "shared" / "corpus").resolve(), False


@pytest.fixture(scope="session")
def corpus() -> Path:
    """Path of the shared corpus. Skips when absent, unless HP6GLUE_CORPUS asks for it (CI): then fails."""
    path, explicit = _corpus_dir()
    if not path.is_dir():
        if explicit or os.environ.get("CI"):
            pytest.fail(f"HP6GLUE_CORPUS={path} does not exist: corpus tests must run here")
        pytest.skip(f"corpus not found at {path} (set HP6GLUE_CORPUS)")
    return path
