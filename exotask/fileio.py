"""Writing files so that they appear complete or not at all.

Every output of exotask (run folders, metrics, configs, plots, CSV recordings, cache entries, ONNX files) is
written into a temporary name beside its destination and renamed into place, so an error, a full disk or a
Ctrl-C never leaves a half-written file. Files and folders get the permissions the user's umask gives, like
any other program's output (``tempfile.mkstemp`` would make them private, 0600).
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ConfigError


def _temporary_name(path: Path, suffix: str = ".tmp") -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}{suffix}")


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to (by any library); it is renamed onto ``path`` when
    the block ends without error and removed otherwise. ``suffix`` keeps a file type for writers that read it
    from the name (matplotlib's ``savefig``); default: the destination's own suffix."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_name(path, (suffix if suffix is not None else path.suffix) + ".part")
    # create it ourselves (O_EXCL, mode 0666 minus the umask) so the final file has the usual permissions
    os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file renamed into place (never half-written)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file renamed into place (never half-written)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def check_new_folder(out: str | os.PathLike, option: str = "--out") -> Path:
    """``out`` as a folder that may be created: an existing file or non-empty folder is a one-line error.
    Call it before any slow work, so the user hears about it at once."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"output folder {out} already exists; choose another {option}")
    return out


@contextmanager
def atomic_folder(out: str | os.PathLike, option: str = "--out") -> Iterator[Path]:
    """Yield a hidden temporary folder beside ``out``; it becomes ``out`` when the block ends without error and
    is removed otherwise, so the folder appears complete or not at all."""
    out = check_new_folder(out, option)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary_name(out, "")
    tmp = tmp.with_name(tmp.name.replace(f".{out.name}.", f".{out.name}.tmp-", 1))
    os.mkdir(tmp, 0o777)  # the umask applies, as for any folder the user creates
    try:
        yield tmp
        check_new_folder(out, option)  # still free? (another process may have taken it meanwhile)
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
