"""The generic CSV recording format (docs/reference/data-format.md): one file per recording.

Optional ``# key: value`` lines first (``rate_hz``, ``subject``, ``recording``), then a header row and one row
per sample. Columns: ``time`` (s, optional when ``rate_hz`` is given), ``acc_x acc_y acc_z`` (m/s²),
``gyro_x gyro_y gyro_z`` (rad/s), optional ``fsr_heel fsr_toe`` or ``contact`` (0/1), optional foot IMU of the
same leg ``foot_acc_x … foot_gyro_z`` (gait events then come from the foot-IMU event detector when there is no
contact or FSR column), optional ``label_<name>`` columns of per-sample strings (empty = unknown). Other columns
are ignored. UTF-8 with or without a byte-order mark.

Time: a sample whose time repeats the previous one (a retransmitted packet) is dropped and counted; lost samples
(intervals of whole multiples of the median) are put back on the grid; times off the grid by more than
``RATE_TOLERANCE`` (a host's jittery clock) are resampled by time onto the uniform grid of the median interval.
Every one of these is noted on the recording; a time that goes back is an error naming the line.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import DataError
from ..fileio import atomic_folder, atomic_write_text
from .gaps import regrid
from .recording import IMU_CHANNELS, Recording

FSR_COLUMNS = ("fsr_heel", "fsr_toe")
FOOT_COLUMNS = tuple("foot_" + c for c in IMU_CHANNELS)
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


def _decode(raw: bytes, path: Path) -> str:
    """UTF-8 text (a spreadsheet's byte-order mark dropped); UTF-16 and other encodings are one line saying so."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")) or b"\x00" in raw[:4096]:
        try:
            wide = raw.decode("utf-16")
            table = "," in wide and "\n" in wide and "\x00" not in wide
        except UnicodeDecodeError:
            table = False
        if table:
            raise DataError(f"{path}: the file is UTF-16 encoded; save it as UTF-8 (e.g. 'CSV UTF-8' in a spreadsheet)")
        raise DataError(f"{path}: not a text file (binary data); a recording is CSV text in UTF-8")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise DataError(f"{path} line {line}: not UTF-8 text (byte {raw[exc.start]:#04x}); save the file as UTF-8") from None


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
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})") from None
    text = _decode(raw, path)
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
        raise DataError(f"{path}: missing column '{missing[0]}'; required: {', '.join(IMU_CHANNELS)} (docs/reference/data-format.md)")
    first = n_meta + 2  # file line number of the first data row (1-based)
    width = len(header)
    for j, r in enumerate(data):
        if len(r) != width:
            raise DataError(f"{path} line {first + j}: expected {width} cells (as in the header), got {len(r)}")
    cols = {h: [r[k].strip() for r in data] for k, h in enumerate(header)}

    imu = np.stack([_column(cols[c], c, path, first) for c in IMU_CHANNELS], axis=1)
    has_foot = [c in cols for c in FOOT_COLUMNS]
    if any(has_foot) and not all(has_foot):
        raise DataError(f"{path}: column '{FOOT_COLUMNS[has_foot.index(False)]}' is missing; a foot IMU needs all of"
                        f" {', '.join(FOOT_COLUMNS)}")
    foot = np.stack([_column(cols[c], c, path, first) for c in FOOT_COLUMNS], axis=1) if all(has_foot) else None
    rate, t = _rate(cols, meta, path, first)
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
    if t is not None and t.size > 1:
        signals = _Signals(imu, foot, fsr, contact, labels)
        signals, valid, notes = _on_grid(t, rate, signals, path)
        imu, foot, fsr, contact, labels = signals
    rid = meta.get("recording") or path.stem
    subject = meta.get("subject") or (path.parent.name if root is not None and path.parent != root else rid)
    return Recording(
        rate=rate, imu=imu.astype(np.float32), fsr=fsr, contact=contact, labels=labels,
        foot_imu=None if foot is None else foot.astype(np.float32),
        subject=subject, recording_id=rid, source=str(path), input_valid=valid, contact_valid=valid, notes=notes,
    )


#: gaps up to this long are filled by interpolation; longer ones are filled too but masked
MAX_FILL_S = 0.2


class _Signals(NamedTuple):
    imu: np.ndarray
    foot: np.ndarray | None
    fsr: np.ndarray | None
    contact: np.ndarray | None
    labels: dict[str, np.ndarray]

    def numeric(self) -> np.ndarray:
        parts = [self.imu] + [p for p in (self.foot, self.fsr) if p is not None]
        if self.contact is not None:
            parts.append(self.contact[:, None].astype(np.float64))
        return np.concatenate(parts, axis=1)

    def rows(self, keep: np.ndarray) -> _Signals:
        return _Signals(*(None if v is None else v[keep] for v in self[:4]),
                        {k: v[keep] for k, v in self.labels.items()})

    def with_numeric(self, values: np.ndarray, nearest: np.ndarray) -> _Signals:
        """These signals on another grid: numeric ``values`` (columns as :meth:`numeric`), labels from the samples
        ``nearest``."""
        imu, k = values[:, :6], 6
        foot = fsr = contact = None
        if self.foot is not None:
            foot, k = values[:, k : k + 6], k + 6
        if self.fsr is not None:
            fsr, k = values[:, k : k + 2].astype(np.float32), k + 2
        if self.contact is not None:
            contact = np.round(values[:, k]).astype(np.int8)
        return _Signals(imu, foot, fsr, contact, {name: v[nearest] for name, v in self.labels.items()})


def _on_grid(t: np.ndarray, rate: float, sig: _Signals, path: Path):
    """The signals on the uniform grid of ``rate`` from ``t[0]``: repeated times dropped, lost samples filled
    (short gaps interpolated, long ones masked), jittery times resampled by time. Returns the signals, the mask
    of trustworthy samples (None: all) and the notes."""
    notes = []
    repeated = np.concatenate(([False], np.diff(t) == 0))
    if repeated.any():
        notes.append(f"{path.name}: {int(repeated.sum())} sample(s) repeating the previous time (retransmitted"
                     " packets) dropped")
        sig, t = sig.rows(~repeated), t[~repeated]
    pos = (t - t[0]) * rate
    counter = np.round(pos).astype(np.int64)
    jitter = float(np.abs(pos - counter).max())
    if jitter <= RATE_TOLERANCE and counter[-1] + 1 == counter.size:
        return sig, None, tuple(notes)
    max_fill = int(round(MAX_FILL_S * rate))
    if jitter <= RATE_TOLERANCE:  # lost samples: put everything on the uniform grid
        values, report = regrid(counter, sig.numeric(), max_fill, str(path))
        notes.append(f"{path.name}: {report.note(rate)}")
        too_long = report.too_long
        grid = np.arange(values.shape[0])
        nearest = np.searchsorted(counter, grid, side="right") - 1  # last real sample
    else:  # a jittery clock: resample by time onto the grid of the median interval
        grid = np.arange(int(np.floor(pos[-1] + 1e-9)) + 1)
        values = np.stack([np.interp(grid, pos, col) for col in sig.numeric().T], axis=1)
        nearest = np.clip(np.searchsorted(pos, grid + 1e-9, side="right") - 1, 0, pos.size - 1)
        after = np.clip(nearest + 1, 0, pos.size - 1)
        too_long = (pos[after] - pos[nearest]) > max_fill + 1
        notes.append(f"{path.name}: time stamps up to {jitter:.0%} of an interval off the {rate:.4g} Hz grid"
                     f" (a jittery clock): resampled by time onto it; {int(too_long.sum())} sample(s) in gaps"
                     f" over {MAX_FILL_S:g} s masked")
    return sig.with_numeric(values, nearest), ~too_long, tuple(notes)


def _rate(cols: dict[str, list[str]], meta: dict[str, str], path: Path, first: int) -> tuple[float, np.ndarray | None]:
    """The sampling rate (the declared one, else the median interval's) and the time column, if any."""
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
        return declared, None
    t = _column(cols["time"], "time", path, first)
    if t.size < 2:
        if declared is None:
            raise DataError(f"{path}: one sample cannot give a sampling rate; add '# rate_hz: N'")
        return declared, t
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        j = int(back[0]) + 1
        raise DataError(f"{path} line {first + j}, column 'time': time goes back, {cols['time'][j]} after"
                        f" {cols['time'][j - 1]} (time must increase)")
    if not (dt > 0).any():
        raise DataError(f"{path} line {first + 1}, column 'time': every sample has the same time {cols['time'][0]}")
    med = float(np.median(dt[dt > 0]))
    rate = 1.0 / med
    if declared is not None and abs(rate / declared - 1) > RATE_TOLERANCE:
        raise DataError(f"{path}: '# rate_hz: {meta['rate_hz']}' disagrees with the time column ({rate:.4g} Hz)")
    return declared or rate, t


def read_folder(path: str | os.PathLike, files: list[Path] | None = None) -> list[Recording]:
    """Every ``*.csv`` recording under ``path`` (recursively, sorted; or the given ``files``); none is an error."""
    root = Path(path)
    if not root.exists():
        raise DataError(f"data folder {root} does not exist")
    if files is None:
        files = [root] if root.is_file() else sorted(root.rglob("*.csv"))
    if not files:
        raise DataError(f"{root}: no *.csv recordings found (format: docs/reference/data-format.md)")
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
    if rec.foot_imu is not None:
        header += list(FOOT_COLUMNS)
        columns += [_format(rec.foot_imu[:, k], "%.6g") for k in range(6)]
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
