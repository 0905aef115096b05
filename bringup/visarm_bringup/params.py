"""Node parameter files (ROS 2 params-file format: ``/node: ros__parameters: {...}``)."""

from __future__ import annotations

from pathlib import Path

import yaml

from visarm_core.files import FileError, parse_yaml, read_yaml
from visarm_core.paths import config_dir


class ParamsError(ValueError):
    """A malformed parameter file: the message names the file and the key."""


def parse_params(text: str | bytes, origin: str) -> dict:
    """``{node_name: {param: value}}`` of a params-file text; ``origin`` names it in errors."""
    try:
        d = parse_yaml(text, origin)
    except FileError as e:
        raise ParamsError(str(e)) from None
    return _node_entries(d, origin)


def _node_entries(d, origin: str) -> dict:
    """``{node_name: {param: value}}`` of a parsed params-file document."""
    d = d or {}
    if not isinstance(d, dict):
        raise ParamsError(f"{origin}: expected '/node_name: ros__parameters:' entries")
    out = {}
    for key, val in d.items():
        if not isinstance(val, dict) or "ros__parameters" not in val:
            raise ParamsError(f"{origin}: '{key}' must hold 'ros__parameters:'")
        # a node's own name: a namespaced run's file (/arm_left/recorder) reads as any other
        key = str(key)
        out[key.lstrip("/") if key.lstrip("/") == ALL_NODES else key.rsplit("/", 1)[-1]] = dict(
            val["ros__parameters"] or {}
        )
    return out


ALL_NODES = "**"


def node_params(params: dict, node: str) -> dict:
    """The parameters a params file gives ``node``: its ``/**:`` entries (every node), then its
    own (which win)."""
    return {**params.get(ALL_NODES, {}), **params.get(node, {})}


def load_params(path: Path | None) -> dict:
    """A params file (default: ``config/params/default.yaml``) as ``{node_name: {param:
    value}}``."""
    path = Path(path) if path else config_dir() / "params" / "default.yaml"
    try:
        d = read_yaml(path, "parameter file")
    except FileError as e:
        raise ParamsError(str(e)) from None
    return _node_entries(d, str(path))


def write_params(params: dict, path: Path, namespace: str = "") -> None:
    """Write ``{node: {param: value}}`` as a ROS 2 params file for nodes in ``namespace``
    (``/arm_left``; ``""``: the root namespace)."""
    ns = namespace.rstrip("/")
    with open(path, "w") as f:
        yaml.safe_dump(
            {f"{ns}/{k}": {"ros__parameters": v} for k, v in params.items()}, f, sort_keys=False
        )
