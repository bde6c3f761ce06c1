"""The generic CSV recording format (docs/data-format.md): one file per recording.

Optional ``# key: value`` lines first (``rate_hz``, ``subject``, ``recording``), then a header row and one row
per sample. Columns: ``time`` (s, optional when ``rate_hz`` is given), ``acc_x acc_y acc_z`` (m/s²),
``gyro_x gyro_y gyro_z`` (rad/s), optional ``fsr_heel fsr_toe`` or ``contact`` (0/1), optional
``label_<name>`` columns of per-sample strings (empty = unknown). Other columns are ignored.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import DataError
from ..fileio import atomic_folder, atomic_write_text
from .gaps import regrid
from .recording import IMU_CHANNELS, Recording

FSR_COLUMNS = ("fsr_heel", "fsr_toe")
LABEL_PREFIX = "label_"
META_KEYS = ("rate_hz", "subject", "recording")
#: sampling must be uniform: every interval within this fraction of the median interval
RATE_TOLERANCE = 0.05


def _meta_and_body(text: str, path: Path) -> tuple[dict[str, str], list[str], int]:
    lines = text.splitlines()
    meta: dict[str, str] = {}
    i = 0
    while i < len(lines) and (lines[i].startswith("#") or not lines[i].strip()):
        body = lines[i].lstrip("#").strip()
        if ":" in body:
            key, value = (p.strip() for p in body.split(":", 1))
            if key in META_KEYS:
                meta[key] = value
        i += 1
    return meta, lines[i:], i  # i lines precede the header


def _column(values: list[str], name: str, path: Path, first_line: int) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64)
    except ValueError:
        for j, v in enumerate(values):
            try:
                float(v)
            except ValueError:
                raise DataError(
                    f"{path} line {first_line + j}, column '{name}': expected a number, got {v!r}"
                ) from None
        raise
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        j = int(bad[0])
        raise DataError(f"{path} line {first_line + j}, column '{name}': expected a finite number, got {values[j]!r}")
    return arr


#: the largest CSV recording read (1 GiB: about 10 million rows, more than a day at 100 Hz)
MAX_FILE_BYTES = 2**30


def read_recording(path: str | os.PathLike, root: Path | None = None) -> Recording:
    """Read and validate one CSV recording; every problem is a one-line :class:`DataError` naming file/line/column."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise DataError(f"{path}: {size / 2**30:.1f} GiB; a recording is read into memory whole, and files over"
                            f" {MAX_FILE_BYTES / 2**30:.0f} GiB (days of samples) are refused: split it into several recordings")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})") from None
    meta, body, n_meta = _meta_and_body(text, path)
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    if not rows:
        raise DataError(f"{path}: no header row (columns {', '.join(IMU_CHANNELS)} are required)")
    header = [h.strip() for h in rows[0]]
    data = [r for r in rows[1:] if r]
    if not data:
        raise DataError(f"{path}: no data rows after the header")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise DataError(f"{path}: column '{dupes[0]}' appears more than once")
    missing = [c for c in IMU_CHANNELS if c not in header]
    if missing:
        raise DataError(f"{path}: missing column '{missing[0]}'; required: {', '.join(IMU_CHANNELS)} (docs/data-format.md)")
    first = n_meta + 2  # file line number of the first data row (1-based)
    width = len(header)
    for j, r in enumerate(data):
        if len(r) != width:
            raise DataError(f"{path} line {first + j}: expected {width} cells (as in the header), got {len(r)}")
    cols = {h: [r[k].strip() for r in data] for k, h in enumerate(header)}

    imu = np.stack([_column(cols[c], c, path, first) for c in IMU_CHANNELS], axis=1)
    rate = _rate(cols, meta, path, first)
    fsr = None
    has_fsr = [c in cols for c in FSR_COLUMNS]
    if any(has_fsr) and not all(has_fsr):
        raise DataError(f"{path}: column '{FSR_COLUMNS[has_fsr.index(False)]}' is missing; FSR needs both {' and '.join(FSR_COLUMNS)}")
    if all(has_fsr):
        fsr = np.stack([_column(cols[c], c, path, first) for c in FSR_COLUMNS], axis=1).astype(np.float32)
    contact = None
    if "contact" in cols:
        contact = _column(cols["contact"], "contact", path, first)
        bad = np.flatnonzero((contact != 0) & (contact != 1))
        if bad.size:
            j = int(bad[0])
            raise DataError(f"{path} line {first + j}, column 'contact': expected 0 or 1, got {cols['contact'][j]!r}")
        contact = contact.astype(np.int8)
    labels = {h[len(LABEL_PREFIX):]: np.array(v, dtype=str) for h, v in cols.items() if h.startswith(LABEL_PREFIX)}
    notes: tuple[str, ...] = ()
    valid = None
    if "time" in cols and len(cols["time"]) > 1:
        t = np.array(cols["time"], dtype=np.float64)
        counter = np.round((t - t[0]) * rate).astype(np.int64)
        if counter[-1] + 1 != counter.size:  # lost samples: put everything on the uniform grid
            imu, fsr, contact, labels, valid, notes = _fill_gaps(counter, rate, imu, fsr, contact, labels, path)
    rid = meta.get("recording") or path.stem
    subject = meta.get("subject") or (path.parent.name if root is not None and path.parent != root else rid)
    return Recording(
        rate=rate, imu=imu.astype(np.float32), fsr=fsr, contact=contact, labels=labels,
        subject=subject, recording_id=rid, source=str(path), input_valid=valid, contact_valid=valid, notes=notes,
    )


#: gaps up to this long are filled by interpolation; longer ones are filled too but masked
MAX_FILL_S = 0.2


def _fill_gaps(counter, rate, imu, fsr, contact, labels, path):
    """Lost samples (gaps in the time column): interpolate short gaps, mask long ones (never shift time)."""
    numeric = [imu] + ([fsr] if fsr is not None else []) + ([contact[:, None].astype(float)] if contact is not None else [])
    values, report = regrid(counter, np.concatenate(numeric, axis=1), int(round(MAX_FILL_S * rate)), str(path))
    imu_g = values[:, :6]
    k = 6
    fsr_g = None
    if fsr is not None:
        fsr_g, k = values[:, k : k + 2].astype(np.float32), k + 2
    contact_g = np.round(values[:, k]).astype(np.int8) if contact is not None else None
    nearest = np.searchsorted(counter, np.arange(values.shape[0]), side="right") - 1  # last real sample
    labels_g = {name: v[nearest] for name, v in labels.items()}
    note = f"{path.name}: {report.note(rate)}"
    return imu_g, fsr_g, contact_g, labels_g, ~report.too_long, (note,)


def _rate(cols: dict[str, list[str]], meta: dict[str, str], path: Path, first: int) -> float:
    declared = None
    if "rate_hz" in meta:
        try:
            declared = float(meta["rate_hz"])
        except ValueError:
            raise DataError(f"{path}: '# rate_hz: {meta['rate_hz']}' is not a number") from None
        if not (np.isfinite(declared) and declared > 0):
            raise DataError(f"{path}: '# rate_hz: {meta['rate_hz']}' must be a positive number")
    if "time" not in cols:
        if declared is None:
            raise DataError(f"{path}: no 'time' column and no '# rate_hz: N' line; one of them is required")
        return declared
    t = _column(cols["time"], "time", path, first)
    if t.size < 2:
        if declared is None:
            raise DataError(f"{path}: one sample cannot give a sampling rate; add '# rate_hz: N'")
        return declared
    dt = np.diff(t)
    back = np.flatnonzero(dt <= 0)
    if back.size:
        j = int(back[0]) + 1
        raise DataError(f"{path} line {first + j}, column 'time': time must increase, got {cols['time'][j]} after {cols['time'][j - 1]}")
    med = float(np.median(dt))
    steps = dt / med
    # lost samples show as intervals of (about) whole multiples of the median; anything else is not uniform
    off = np.flatnonzero((np.abs(steps - np.round(steps)) > RATE_TOLERANCE * np.round(steps).clip(1)) | (steps < 0.5))
    if off.size:
        j = int(off[0]) + 1
        raise DataError(
            f"{path} line {first + j}, column 'time': sampling is not uniform (interval {dt[j - 1]:.6g} s, "
            f"median {med:.6g} s); resample the recording first"
        )
    rate = 1.0 / med
    if declared is not None and abs(rate / declared - 1) > RATE_TOLERANCE:
        raise DataError(f"{path}: '# rate_hz: {meta['rate_hz']}' disagrees with the time column ({rate:.4g} Hz)")
    return declared or rate


def read_folder(path: str | os.PathLike, files: list[Path] | None = None) -> list[Recording]:
    """Every ``*.csv`` recording under ``path`` (recursively, sorted; or the given ``files``); none is an error."""
    root = Path(path)
    if not root.exists():
        raise DataError(f"data folder {root} does not exist")
    if files is None:
        files = [root] if root.is_file() else sorted(root.rglob("*.csv"))
    if not files:
        raise DataError(f"{root}: no *.csv recordings found (format: docs/data-format.md)")
    recs = [read_recording(f, root if root.is_dir() else None) for f in files]
    seen: dict[str, str] = {}
    for r in recs:
        if r.recording_id in seen:
            raise DataError(f"{r.source}: recording id '{r.recording_id}' is also used by {seen[r.recording_id]}")
        seen[r.recording_id] = r.source
    return recs


def _format(values: np.ndarray, fmt: str) -> list[str]:
    return [fmt % v for v in values]


def write_recording(rec: Recording, path: str | os.PathLike) -> None:
    """Write a recording in the generic format (atomically: a temporary file renamed into place)."""
    path = Path(path)
    header = ["time", *IMU_CHANNELS]
    columns = [_format(np.arange(rec.n_samples) / rec.rate, "%.6f")]
    columns += [_format(rec.imu[:, k], "%.6g") for k in range(6)]
    if rec.fsr is not None:
        header += list(FSR_COLUMNS)
        columns += [_format(rec.fsr[:, k], "%.6g") for k in range(2)]
    if rec.contact is not None:
        header.append("contact")
        columns.append([str(int(v)) for v in rec.contact])
    for name, values in rec.labels.items():
        header.append(LABEL_PREFIX + name)
        columns.append([str(v) for v in values])
    buf = io.StringIO()
    buf.write(f"# rate_hz: {rec.rate:g}\n# subject: {rec.subject}\n# recording: {rec.recording_id}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(zip(*columns))
    atomic_write_text(path, buf.getvalue())


def write_folder(recs: Iterable[Recording], out: str | os.PathLike) -> Path:
    """Write recordings as ``<out>/<recording>.csv``; the folder appears complete or not at all."""
    with atomic_folder(out) as tmp:
        for r in recs:
            write_recording(r, tmp / f"{r.recording_id}.csv")
    return Path(out)
