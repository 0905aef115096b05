"""Where visarm finds its shipped configuration files."""

from __future__ import annotations

import os
from pathlib import Path


def config_dir() -> Path:
    """The ``config/`` folder: ``$VISARM_CONFIG`` or the repository's own."""
    env = os.environ.get("VISARM_CONFIG")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "config"
        if (cand / "robots").is_dir():
            return cand
    raise FileNotFoundError("visarm config/ folder not found; set VISARM_CONFIG")


def default_scenario() -> Path:
    """Path of the default scenario file."""
    return config_dir() / "scenarios" / "default.yaml"
