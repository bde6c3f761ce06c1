"""Put onnxruntime's C API headers in examples/c/include/, from Debian's ``libonnxruntime-dev`` package.

The onnxruntime wheel on PyPI ships the shared library (``onnxruntime/capi/libonnxruntime.so.*``) but no header;
Debian's package serves the headers of onnxruntime 1.21 (C API version 21). The C API is backward compatible:
a program built against the version-21 header runs on any newer library, such as the 1.2x/1.3x one the wheel
installs. Only the headers are taken (no library, no install into the system); the ``.deb`` is checked against
the SHA-256 Debian's package index gives for it.

    python examples/c/fetch_headers.py            # → examples/c/include/onnxruntime_c_api.h, ...

Standard library only; works wherever deb.debian.org can be reached (any OS: the headers are the same).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import lzma
import sys
import tarfile
import urllib.request
from pathlib import Path

MIRROR = "https://deb.debian.org/debian"
PACKAGE = "libonnxruntime-dev"
#: the file this was written against, and its SHA-256 in Debian's trixie index
PINNED = ("pool/main/o/onnxruntime/libonnxruntime-dev_1.21.0+dfsg-1_amd64.deb",
          "14f7d959d5deacbcf1504830d4189f91fc67382b399ed9ae9d3aa9c4050ced08")
SUITES = ("trixie", "sid")


def fetch(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=120) as r:
        return r.read()


def candidates():
    """(file, SHA-256): the pinned file, then the package in each suite's current index (the pinned file leaves the
    pool once a newer version replaces it)."""
    yield PINNED
    for suite in SUITES:
        try:
            text = lzma.decompress(fetch(f"{MIRROR}/dists/{suite}/main/binary-amd64/Packages.xz")).decode()
        except OSError:
            continue
        for entry in text.split("\n\n"):
            fields = dict(line.split(": ", 1) for line in entry.splitlines() if ": " in line and line[0] != " ")
            if fields.get("Package") == PACKAGE:
                yield fields["Filename"], fields["SHA256"]


def ar_member(deb: bytes, prefix: str) -> tuple[str, bytes]:
    """The first member of a Debian package (an ar archive) whose name starts with ``prefix``."""
    if not deb.startswith(b"!<arch>\n"):
        raise ValueError("not a Debian package")
    at = 8
    while at < len(deb):
        header = deb[at : at + 60]
        name, size = header[:16].decode().strip().rstrip("/"), int(header[48:58])
        body = deb[at + 60 : at + 60 + size]
        if name.startswith(prefix):
            return name, body
        at += 60 + size + size % 2
    raise ValueError(f"no {prefix}* in the package")


def headers(deb: bytes, out: Path) -> list[Path]:
    """Write the package's ``usr/include/onnxruntime/**.h`` under ``out``."""
    _, data = ar_member(deb, "data.tar")
    written = []
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        for member in tar.getmembers():
            name = member.name.lstrip("./")
            if member.isfile() and name.startswith("usr/include/onnxruntime/") and name.endswith(".h"):
                target = out / name[len("usr/include/onnxruntime/"):]
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(tar.extractfile(member).read())
                written.append(target)
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "include")
    args = ap.parse_args()
    if (args.out / "onnxruntime_c_api.h").is_file():
        print(f"onnxruntime headers already in {args.out}")
        return 0
    errors = []
    for filename, sha in candidates():
        try:
            deb = fetch(f"{MIRROR}/{filename}")
        except OSError as exc:
            errors.append(f"{filename}: {exc}")
            continue
        if hashlib.sha256(deb).hexdigest() != sha:
            errors.append(f"{filename}: SHA-256 differs from Debian's index")
            continue
        written = headers(deb, args.out)
        print(f"onnxruntime headers ({filename.rsplit('/', 1)[-1]}): {len(written)} files in {args.out}")
        return 0
    print(f"error: no {PACKAGE} could be fetched from {MIRROR}: {'; '.join(errors) or 'not in the index'}",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
