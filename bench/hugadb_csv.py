"""One HuGaDB person as a team's own CSV folder: what a lab with a thigh and a foot IMU would record.

``convert(HUGADB_FOLDER, SUBJECT, OUT)`` reads the person's files with the HuGaDB reader (left leg, its default
options) and writes each recording in exotask's generic CSV format with the thigh IMU, the foot-IMU columns
``foot_acc_x … foot_gyro_z`` and the terrain labels, and no contact column: gait events then come from the foot-IMU
event detector, as they do for the HuGaDB files. Used by ``tests/unit/plugins/test_hugadb_as_csv.py`` (the same
windows and labels) and ``bench/bench_csv_calibration.py`` (the same calibration). The converted files are written
where it is told, never into the repository.
"""

from __future__ import annotations

from pathlib import Path

from exotask.contracts.reader import open_data
from exotask.recordings.csvformat import write_folder
from exotask.recordings.recording import Recording


def person(hugadb: Path, subject: str, options: dict | None = None) -> list[Recording]:
    """The person's recordings as the HuGaDB reader gives them (with these reader options)."""
    recs, _ = open_data(hugadb, "hugadb", options or {})
    mine = [r for r in recs if r.subject == subject]
    if not mine:
        raise SystemExit(f"{hugadb}: no recordings of subject {subject}")
    return mine


def as_csv_recordings(recs: list[Recording]) -> list[Recording]:
    """The recordings a CSV folder of them holds: thigh and foot IMU, terrain labels, nothing else."""
    return [Recording(rate=r.rate, imu=r.imu, foot_imu=r.foot_imu, labels={"terrain": r.labels["terrain"]},
                      subject=r.subject, recording_id=r.recording_id, source=r.source) for r in recs]


def convert(hugadb: Path, subject: str, out: Path, options: dict | None = None) -> Path:
    """Write subject's recordings (read with these HuGaDB reader options) as a generic CSV folder ``out`` (which
    must not exist)."""
    recs = person(hugadb, subject, options)
    unusable = [r.recording_id for r in recs if r.input_valid is not None or r.contact_valid is not None]
    if unusable:  # a CSV file has no column for masked stretches: pick a person the reader masks nothing of
        raise SystemExit(f"subject {subject}: the HuGaDB reader masks samples of {', '.join(unusable)}")
    return write_folder(as_csv_recordings(recs), out)

