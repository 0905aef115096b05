"""The shadow-map pass of PyBullet's EGL renderer plugin, switched as ``getCameraImage`` asks.

The plugin's OpenGL renderer draws a shadow map before every image whenever its
file-level flag ``useShadowMap`` is set, which it always is: ``getCameraImage(shadow=0)``,
``COV_ENABLE_SHADOWS`` and ``shadowMapResolution`` never reach it. That pass costs most of
a render (measured on llvmpipe, 640 x 480: 47 ms of CPU with it, 19 ms without), whatever
the image size. visarm renders without shadows (``shadow=0``), so it clears the flag.

The flag is a local symbol of the plugin's shared object, not exported: its address is the
object's load bias (``/proc/self/maps``) plus the symbol's value in the file's ``.symtab``.
Every step is checked (ELF64 little endian, a 1-byte symbol in a writable mapping holding
0 or 1); if any check fails nothing is written and the renderer keeps its shadow pass.
"""

from __future__ import annotations

import ctypes
import functools
import os
import struct
from pathlib import Path

SYMBOL = b"useShadowMap"
_SHT_SYMTAB = 2
_PT_LOAD = 1


def elf_symbol(path: str | Path, name: bytes) -> tuple[int, int] | None:
    """``(value, size)`` of the symbol ``name`` in an ELF64 little-endian file's ``.symtab``.

    None when the file is not ELF64 LE, has no symbol table, or lacks the symbol.
    """
    return _symbol(Path(path).read_bytes(), name)


def _symbol(data: bytes, name: bytes) -> tuple[int, int] | None:
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return None
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [
        struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)
    ]
    for sh_type, offset, size, link in ((s[1], s[4], s[5], s[6]) for s in sections):
        if sh_type != _SHT_SYMTAB:
            continue
        strtab = sections[link][4]
        for off in range(offset, offset + size, 24):
            st_name, _, _, _, value, sym_size = struct.unpack_from("<IBBHQQ", data, off)
            start = strtab + st_name
            if data[start : data.index(b"\0", start)] == name:
                return value, sym_size
    return None


def _lowest_load_vaddr(data: bytes) -> int:
    """The lowest ``PT_LOAD`` virtual address of an ELF64 LE file's bytes (0 for shared
    objects)."""
    (phoff,) = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    vaddrs = [
        struct.unpack_from("<IIQQ", data, phoff + i * phentsize)[3]
        for i in range(phnum)
        if struct.unpack_from("<I", data, phoff + i * phentsize)[0] == _PT_LOAD
    ]
    return min(vaddrs) & ~0xFFF if vaddrs else 0


def _mappings(path: str | Path) -> list[tuple[int, int, str, int]]:
    """This process's mappings of the file: ``(start, end, perms, file offset)``."""
    real = os.path.realpath(path)
    out = []
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split(maxsplit=5)
            if len(parts) == 6 and os.path.realpath(parts[5].strip()) == real:
                start, end = (int(x, 16) for x in parts[0].split("-"))
                out.append((start, end, parts[1], int(parts[2], 16)))
    return out


@functools.lru_cache(maxsize=4)
def _file_layout(real_path: str) -> tuple[tuple[int, int] | None, int]:
    """The flag's symbol and the file's lowest load address (the file is read once)."""
    data = Path(real_path).read_bytes()
    sym = _symbol(data, SYMBOL)
    return sym, _lowest_load_vaddr(data) if sym is not None else 0


def _flag(path: str | Path) -> ctypes.c_uint8 | None:
    """The plugin's ``useShadowMap`` byte in this process's memory, or None if not found safely."""
    if not os.path.exists("/proc/self/maps"):
        return None
    sym, lowest = _file_layout(os.path.realpath(path))
    maps = _mappings(path)
    first = [m for m in maps if m[3] == 0]
    if sym is None or sym[1] != 1 or not first:
        return None
    address = min(m[0] for m in first) - lowest + sym[0]
    if not any(s <= address < e and p.startswith("rw") for s, e, p, _ in maps):
        return None
    flag = ctypes.c_uint8.from_address(address)
    return flag if flag.value in (0, 1) else None


def set_shadow_pass(path: str | Path, enabled: bool) -> bool:
    """Switch the loaded EGL plugin's shadow-map pass; True if the flag was found and set.

    Args:
        path: the plugin's shared object (``pkgutil.get_loader("eglRenderer")``), already
            loaded into this process by ``pybullet.loadPlugin``.
        enabled: draw the shadow map before each image (the plugin's own default).
    The flag is the plugin's, shared by every PyBullet client of the process.
    """
    flag = _flag(path)
    if flag is None:
        return False
    flag.value = int(enabled)
    return True


def shadow_pass(path: str | Path) -> bool | None:
    """Whether the loaded plugin draws its shadow-map pass (None if the flag is not found)."""
    flag = _flag(path)
    return None if flag is None else bool(flag.value)
