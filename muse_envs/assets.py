"""Locate the project's asset folder (MJCF models, calibration files, checkpoints)."""

from __future__ import annotations

import os
from pathlib import Path

_ENV_VAR = "MUSE_ENVS_ASSETS"


def assets_dir() -> Path:
    """The ``assets/`` folder: $MUSE_ENVS_ASSETS if set, else the repository's top-level ``assets/``."""
    override = os.environ.get(_ENV_VAR)
    if override:
        path = Path(override)
    else:
        path = Path(__file__).resolve().parent.parent / "assets"
    if not path.is_dir():
        raise FileNotFoundError(
            f"asset folder {path} not found; install MuseEnvs from a source checkout (pip install -e .) "
            f"or point ${_ENV_VAR} at the repository's assets/ folder")
    return path


def asset_path(*parts: str) -> Path:
    """Path of a file under assets/, refusing names that climb out of it."""
    root = assets_dir().resolve()
    path = (root / Path(*parts)).resolve()
    if root not in path.parents and path != root:
        raise ValueError(f"asset path {Path(*parts)} escapes the assets folder {root}")
    return path
