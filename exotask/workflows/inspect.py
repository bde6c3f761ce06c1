"""`exotask data inspect`: what a recording set holds and how its labels come out, before any training."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import DataSettings
from ..contracts.reader import open_data
from ..errors import DataError
from ..gait.contact import ContactSettings, phase_labels, recording_contact, recording_cycles
from ..gait.foot_imu import detect
from ..recordings.alignment import FrameSignature, match_frames, signature
from ..recordings.mounting import mounting, parse_posture
from ..recordings.recording import CONTACT, Recording
from . import plots


def inspect_recording(rec: Recording, contact: ContactSettings, by: str,
                      gait: dict[str, np.ndarray] | None = None) -> dict[str, Any]:
    """Duration, rate, samples per value of every label column, gait cycles and stance fraction per value of the
    label ``by`` (cycles that span several values count as ``mixed/other``), faults and masked samples.
    ``gait``: receives the recording's mask of samples inside labelled gait cycles, by recording id."""
    group = rec.labels.get(by)
    row: dict[str, Any] = {
        "recording": rec.recording_id, "subject": rec.subject, "seconds": round(rec.duration, 2), "rate_hz": rec.rate,
        "samples_per_label": {name: dict(Counter(str(v) for v in values if v)) for name, values in rec.labels.items()},
        "faults": list(rec.notes),
        "input_masked_samples": int((~rec.input_valid).sum()) if rec.input_valid is not None else 0,
    }
    if CONTACT in rec.provides():
        rep: dict[str, int] = {}
        cyc = recording_cycles(rec, contact, rep)
        if gait is not None:
            gait[rec.recording_id] = phase_labels(rec.n_samples, cyc)[1]
        per: dict[str, list[float]] = {}
        for s, f, e in zip(cyc.start, cyc.strike, cyc.end):
            t = group[s:e] if group is not None else np.array(["?"])
            key = str(t[0]) if (t == t[0]).all() and t[0] else "mixed/other"
            per.setdefault(key, []).append((e - f) / (e - s))
        row["cycles_per_group"] = {k: len(v) for k, v in per.items()}
        row["stance_fraction"] = {k: [round(float(np.median(v)), 3), round(float(np.min(v)), 3),
                                      round(float(np.max(v)), 3)] for k, v in per.items()}
        row["masked_cycles"] = rep.get("masked_cycles", 0)
    return row


@dataclass(frozen=True)
class MountingCheck:
    """How ``exotask data inspect`` checks each person's sensor mounting (:mod:`exotask.recordings.mounting`):
    ``posture``, ``LABEL=VALUE``, the known posture in which gravity in the sensor frame is estimated; a person
    further than ``limit_deg`` from the other people is flagged."""

    posture: str
    limit_deg: float = 20.0
    #: a model (checkpoint, exported .onnx or its .json) whose sensor frame the data's is compared with
    against: str | None = None


def inspect(data: DataSettings, by: str | None, check: MountingCheck,
            contact: ContactSettings | None = None) -> dict[str, Any]:
    """The report of ``exotask data inspect`` on the recordings of ``data`` (its path, format and reader options);
    ``by``: the label column cycles are counted per (None: the recordings' first label column)."""
    try:
        known = parse_posture(check.posture)
    except ValueError as exc:
        raise DataError(f"--posture: {exc}") from None
    recs, reader = open_data(data.path, data.format, data.options)
    by = by or next((k for r in recs for k in r.labels), "")
    contact = contact or ContactSettings()
    gait: dict[str, np.ndarray] = {}
    rows = [inspect_recording(r, contact, by, gait) for r in recs]
    people = mounting(recs, known, gait, check.limit_deg)
    report = {"path": str(Path(data.path).resolve()), "format": reader.name, "group_by": by, "recordings": rows,
              "mounting": {"posture": check.posture, "limit_deg": check.limit_deg,
                           "subjects": [m.record() for m in people]},
              "excluded": dict(sorted(reader.excluded.items()))}
    if check.against is not None:
        new = signature(recs)
        match = match_frames(new, model_frame(Path(check.against)))
        report["frame"] = {"against": check.against, "options": dict(data.options), **match.record(),
                           "data": new.record()}
    return report


def model_frame(path: Path) -> FrameSignature:
    """The frame a model was trained in (its training data's gravity and swing directions), from a checkpoint
    (needs torch), an exported ``.onnx`` or the ``.json`` beside it."""
    if not path.is_file():
        raise DataError(f"--against: model file {path} does not exist")
    if path.suffix == ".json":
        import json

        try:
            record = json.loads(path.read_text()).get("frame_reference")
        except (ValueError, AttributeError):
            raise DataError(f"--against: {path} is not the metadata of an exported model") from None
    elif path.suffix == ".onnx":
        from ..stream import read_metadata

        record = read_metadata(path).get("frame_reference")
    else:
        from ..model.checkpoint import read_checkpoint
        from .recordings import frame_reference, recordings_from_desc

        meta = read_checkpoint(path)["exotask"]
        record = meta.get("frame_reference") or frame_reference(recordings_from_desc(meta["data"]))
    if record is None:
        raise DataError(f"--against: {path} does not record the frame it was trained in (its training data held no"
                        " walking, or it was exported before exotask recorded it; export it again)")
    return FrameSignature.of_record(record)


#: how much of a recording ``exotask data inspect --plot`` draws (the stretch with the most labelled cycles)
PLOT_SECONDS = 12.0


def plot_recording(data: DataSettings, recording: str, out: Path, contact: ContactSettings | None = None) -> Path:
    """PNG of a recording's foot signal with the detected events and the resulting gait-phase labels."""
    seconds = PLOT_SECONDS
    recs, _ = open_data(data.path, data.format, data.options)
    match = [r for r in recs if r.recording_id == recording]
    if not match:
        raise DataError(f"no recording '{recording}' in {data.path}; e.g. {', '.join(r.recording_id for r in recs[:3])}")
    rec = match[0]
    contact = contact or ContactSettings()
    if CONTACT not in rec.provides():
        raise DataError(f"recording '{recording}' has no foot-contact source to plot")
    on = recording_contact(rec, contact)
    cyc = recording_cycles(rec, contact, contact=on)
    phase, valid = phase_labels(rec.n_samples, cyc)
    t = np.arange(rec.n_samples) / rec.rate
    # show the stretch with the most labelled cycles
    start = 0
    if len(cyc):
        span = int(seconds * rec.rate)
        counts = [np.sum((cyc.start >= s0) & (cyc.start < s0 + span)) for s0 in cyc.start]
        start = int(cyc.start[int(np.argmax(counts))])
    sl = slice(max(start - int(rec.rate), 0), min(start + int(seconds * rec.rate), rec.n_samples))
    fig, (ax1, ax2) = plots.new_figure(11, 6, nrows=2, sharex=True)
    if rec.foot_imu is not None:
        ev = detect(rec.foot_imu[:, :3], rec.foot_imu[:, 3:], rec.rate, contact.foot)
        ax1.plot(t[sl], ev.sagittal[sl], color="k", lw=1, label="foot sagittal angular rate (rad/s)")
        ylabel = "rad/s"
    else:
        signal = rec.fsr.sum(axis=1) if rec.fsr is not None else rec.contact.astype(float)
        ax1.plot(t[sl], signal[sl], color="k", lw=1, label="foot contact signal")
        ylabel = "FSR / contact"
    ax1.fill_between(t[sl], 0, 1, where=on[sl], transform=ax1.get_xaxis_transform(), color="tab:green", alpha=0.15,
                     label="contact (FSP → FLP)")
    for s_, f_ in zip(cyc.start, cyc.strike):
        if sl.start <= s_ < sl.stop:
            ax1.axvline(s_ / rec.rate, color="tab:red", lw=0.8)
        if sl.start <= f_ < sl.stop:
            ax1.axvline(f_ / rec.rate, color="tab:blue", lw=0.8)
    ax1.plot([], [], color="tab:red", label="FLP (foot off, 0 %)")
    ax1.plot([], [], color="tab:blue", label="FSP (foot strike, 40 %)")
    ax1.set_ylabel(ylabel)
    ax1.legend(fontsize=8, loc="upper right")
    ax1.set_title(f"{rec.recording_id} (subject {rec.subject}, {rec.rate:g} Hz)", fontsize=10)
    ph = np.where(valid, phase, np.nan)
    ax2.plot(t[sl], ph[sl], color="tab:purple")
    ax2.set_ylabel("gait-phase label (%)")
    ax2.set_xlabel("time (s)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    return plots.save(fig, out)
