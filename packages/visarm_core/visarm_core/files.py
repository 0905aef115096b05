"""Reading the YAML files users give visarm (scenarios, robots, layouts, parameters,
experiments): one reader, so every file gets the same limits and the same one-line errors.

A file is read as UTF-8 text of at most :data:`MAX_BYTES`; its YAML may expand (aliases
counted every time they are used) to at most :data:`MAX_NODES` values — an alias "bomb" of a
few lines is refused instead of exhausting the memory of whatever walks it.
"""

from __future__ import annotations

from pathlib import Path

import yaml

MAX_BYTES = 16 * 1024 * 1024
MAX_NODES = 1_000_000
#: libyaml's parser where PyYAML was built with it (ten times faster: every node reads its
#: scenario and parameters at start-up), the same safe constructor either way
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class FileError(ValueError):
    """A file that cannot be used: missing, unreadable, too large, not UTF-8, not YAML."""


def expanded_size(obj, limit: int = MAX_NODES) -> int:
    """How many values ``obj`` holds with shared (aliased) parts counted at every use; stops
    counting past ``limit``."""
    memo: dict[int, int] = {}

    def size(o) -> int:
        if isinstance(o, (dict, list, tuple)):
            key = id(o)
            if key in memo:
                return memo[key]
            memo[key] = limit + 1  # a cycle (a recursive alias) is over the limit
            items = list(o.items()) if isinstance(o, dict) else list(o)
            total = 1
            for it in items:
                total += sum(size(x) for x in it) if isinstance(o, dict) else size(it)
                if total > limit:
                    break
            memo[key] = total
            return total
        return 1

    return size(obj)


def parse_yaml(text: str | bytes, origin: str):
    """The YAML document of ``text`` (``origin`` names it in errors); FileError when it is not
    UTF-8, not YAML or expands past :data:`MAX_NODES`."""
    if isinstance(text, bytes):
        if len(text) > MAX_BYTES:
            raise FileError(f"{origin}: larger than {MAX_BYTES // 2**20} MB")
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise FileError(f"{origin}: not UTF-8 text") from None
    if "\x00" in text:
        raise FileError(f"{origin}: not a text file")
    try:
        d = yaml.load(text, Loader=_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as e:
        raise FileError(f"{origin}: not valid YAML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise FileError(f"{origin}: nested too deeply") from None
    if expanded_size(d) > MAX_NODES:
        raise FileError(f"{origin}: expands to more than {MAX_NODES} values (YAML aliases)")
    return d


def read_yaml(path: str | Path, what: str = "file"):
    """The YAML document of the file ``path`` (``what`` it is, for the errors: "scenario file",
    ...); FileError naming the path when it cannot be used."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_BYTES:
            raise FileError(f"{p}: {what} larger than {MAX_BYTES // 2**20} MB")
        data = p.read_bytes()
    except FileNotFoundError:
        raise FileError(f"{p}: {what} not found") from None
    except IsADirectoryError:
        raise FileError(f"{p}: {what} is a directory") from None
    except OSError as e:
        raise FileError(f"{p}: cannot read the {what}: {e.strerror or e}") from None
    return parse_yaml(data, str(p))


def read_yaml_mapping(path: str | Path, what: str, error: type[Exception], allowed=None) -> dict:
    """The top-level mapping of the YAML file ``path``; ``error`` (the caller's error class)
    naming the path when the file cannot be read, is not a mapping, or (``allowed`` given) has
    keys not among ``allowed``."""
    try:
        d = read_yaml(path, what)
    except FileError as e:
        raise error(str(e)) from None
    if not isinstance(d, dict):
        raise error(f"{path}: expected a mapping at the top level")
    unknown = sorted(set(d) - set(allowed)) if allowed is not None else []
    if unknown:
        raise error(f"{path}: unknown key(s) {unknown} (allowed: {', '.join(sorted(allowed))})")
    return d
