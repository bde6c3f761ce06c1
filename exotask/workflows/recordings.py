"""The recordings a config (or a checkpoint's data description) names, and a one-line description of them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import DataSettings
from ..contracts.reader import read_data
from ..errors import DataError
from ..recordings.alignment import signature
from ..recordings.recording import Recording, of_subjects
from ..recordings.synth import generate


def load_recordings(data: DataSettings, source: str = "data options") -> tuple[list[Recording], dict[str, Any]]:
    """The recordings a data setting names, and a plain description of them for the checkpoint."""
    if data.path is None:
        recs = generate(data.synth)
        desc: dict[str, Any] = {"kind": "synthetic", "synth": data.synth.model_dump(mode="json")}
    else:
        path = Path(data.path).expanduser()
        recs, fmt = read_data(path, data.format, data.options, source=source)
        desc = {"kind": "path", "path": str(path.resolve()), "format": fmt, "options": dict(data.options)}
    if data.subjects is not None or data.exclude_subjects:
        keep = of_subjects(recs, data.subjects, data.exclude_subjects)
        if not keep:
            have = sorted({r.subject for r in recs})
            raise DataError(f"no recordings left after the subject filter; subjects in the data: {', '.join(have)}")
        recs = keep
        desc.update(subjects=data.subjects, exclude_subjects=list(data.exclude_subjects))
    desc["recordings"] = len(recs)
    desc["rates"] = sorted({float(r.rate) for r in recs})
    return recs, desc


def frame_reference(recordings: list[Recording]) -> dict[str, Any] | None:
    """The training data's :class:`~exotask.recordings.alignment.FrameSignature` as plain data (None when the
    recordings hold no walking to read it from)."""
    try:
        return signature(recordings).record()
    except DataError:
        return None


def settings_from_desc(desc: dict[str, Any]) -> DataSettings:
    """The data settings a checkpoint's data description stands for."""
    filters = {"subjects": desc.get("subjects"), "exclude_subjects": desc.get("exclude_subjects", [])}
    if desc["kind"] == "synthetic":
        return DataSettings(synth=desc["synth"], **filters)
    return DataSettings(path=desc["path"], format=desc.get("format"), options=desc.get("options", {}), **filters)


def recordings_from_desc(desc: dict[str, Any]) -> list[Recording]:
    """The recordings a checkpoint's data description names (synthetic settings or a path)."""
    return load_recordings(settings_from_desc(desc), "checkpoint data options")[0]


def describe_data(desc: dict[str, Any]) -> str:
    who = ""
    if desc.get("subjects") is not None or desc.get("exclude_subjects"):
        who = (f", subjects {', '.join(desc['subjects'])}" if desc.get("subjects") is not None
               else f", without subjects {', '.join(desc['exclude_subjects'])}")
    if desc["kind"] == "synthetic":
        s = desc["synth"]
        return (f"built-in synthetic data ({s['subjects']} subjects × {len(s['terrains'])} terrains × "
                f"{len(s['cadences'])} cadences, {s['seconds']:g} s each, {s['rate']:g} Hz, seed {s['seed']}){who}")
    fmt = f" {desc['format']}" if desc.get("format") else ""
    return f"{desc['recordings']}{fmt} recordings from {desc['path']}{who}"
