"""A content-addressed disk cache for costly, deterministic answers (today: the stability analysis
of a linearised system, workbench.model.system.linear_stability: ~0.6 s of the README example's
~0.9 s set-up).

An entry's key is the SHA-256 of everything its answer depends on (the input arrays' bytes, dtype
and shape, the scalars, and a version string of the algorithm), so an entry can never answer a
different question: change a parameter, the matrices change, the key changes. Entries are small
JSON files written to a temporary file and renamed into place (two processes writing the same
entry write the same bytes); an unreadable or malformed entry is a miss and is rewritten.

Where: the folder named by the environment variable ``RAILBENCH_CACHE_DIR``, else
``$XDG_CACHE_HOME/railbench``, else ``~/.cache/railbench``. ``RAILBENCH_CACHE_DIR=off`` turns the
cache off (nothing read, nothing written); so does a folder that cannot be created or written.
Deleting the folder at any time is safe.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

CACHE_ENV = "RAILBENCH_CACHE_DIR"


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    env = os.environ.get(CACHE_ENV, "").strip()
    if env.lower() in ("off", "none", "0"):
        return None
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(xdg) if xdg else Path.home() / ".cache") / "railbench"


def key_of(kind: str, version: str, arrays: tuple[np.ndarray, ...] = (), **scalars: Any) -> str:
    """SHA-256 (hex) of the entry kind, the algorithm version, each array's dtype, shape and bytes
    (C order) and the scalars (repr, sorted by name)."""
    h = hashlib.sha256()
    h.update(f"{kind}\0{version}\0".encode())
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}\0".encode())
        h.update(a.tobytes())
    for name in sorted(scalars):
        h.update(f"{name}={scalars[name]!r}\0".encode())
    return h.hexdigest()


def _path(kind: str, key: str) -> Path | None:
    d = cache_dir()
    return None if d is None else d / kind / f"{key}.json"


def load(kind: str, key: str) -> dict | None:
    """The stored entry (a dict), or None: off, missing, unreadable or not an object."""
    p = _path(kind, key)
    if p is None:
        return None
    try:
        value = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) and value.get("key") == key else None


def store(kind: str, key: str, value: dict) -> bool:
    """Write an entry atomically (temporary file, then rename); False when the cache is off or the
    folder cannot be written (the answer is then simply not kept)."""
    p = _path(kind, key)
    if p is None:
        return False
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump({**value, "key": key}, f)
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return False
    return True


def entries() -> list[Path]:
    """Every entry file in the cache (empty when the cache is off or has no folder yet)."""
    d = cache_dir()
    if d is None or not d.is_dir():
        return []
    return sorted(p for p in d.glob("*/*.json") if p.is_file() and not p.name.startswith(".tmp-"))


def clear() -> int:
    """Delete every entry and leftover temporary file of the cache; the number of entries deleted.
    Nothing else in the folder is touched."""
    d = cache_dir()
    if d is None or not d.is_dir():
        return 0
    gone = 0
    for p in d.glob("*/*.json"):
        try:
            p.unlink()
            gone += not p.name.startswith(".tmp-")
        except FileNotFoundError:
            pass
    return gone
