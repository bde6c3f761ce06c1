"""A small on-disk cache for parsed recordings, so a second read of a data set does not re-parse text.

Entries are keyed on the file's resolved path, size and modification time and the parser's version; they
live in ``$EXOTASK_CACHE_DIR`` (default: ``$XDG_CACHE_HOME/exotask`` or ``~/.cache/exotask``). Writes go to a
temporary file renamed into place, so two processes filling the cache at once never leave a torn entry.
``EXOTASK_NO_CACHE=1`` turns it off.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_path


def cache_dir() -> Path:
    if os.environ.get("EXOTASK_CACHE_DIR"):
        return Path(os.environ["EXOTASK_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    return Path(base) / "exotask"


def cache_key(path: Path, version: int) -> str:
    st = path.stat()
    raw = f"{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{version}"
    return hashlib.sha1(raw.encode()).hexdigest()


def cached(namespace: str, path: Path, version: int, compute: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``compute()`` for ``path``, or its cached result. Arrays are stored as arrays, the rest as JSON."""
    if os.environ.get("EXOTASK_NO_CACHE") == "1":
        return compute()
    folder = cache_dir() / namespace
    entry = folder / f"{cache_key(path, version)}.npz"
    if entry.is_file():
        try:
            with np.load(entry, allow_pickle=False) as z:
                out = json.loads(str(z["__meta__"]))
                out.update({k: z[k] for k in z.files if k != "__meta__"})
                return out
        except Exception:  # a damaged entry is recomputed, never trusted
            pass
    value = compute()
    arrays = {k: v for k, v in value.items() if isinstance(v, np.ndarray)}
    meta = {k: v for k, v in value.items() if not isinstance(v, np.ndarray)}
    try:
        with atomic_path(entry) as tmp, open(tmp, "wb") as f:
            np.savez(f, __meta__=np.array(json.dumps(meta)), **arrays)
    except OSError:  # a read-only or full cache only costs speed
        pass
    return value
