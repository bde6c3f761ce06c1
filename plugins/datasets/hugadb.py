"""HuGaDB v1 (Chereshnev & Kertész-Farkas, AIST 2017) as published: ``HuGaDB_v1_<activity>_<subject>_<nn>.txt``,
also ``.txt.xz`` / ``.txt.gz``.

- 4 header lines (``#Activity``, ``#ActivityID``, ``#Date``, the 39 tab-separated column names), then one row of
  raw int16 values per sample: 6 IMUs (RF RS RT LF LS LT: right/left foot, shin, thigh) × acc xyz, gyro xyz,
  then EMG_r, EMG_l, act.
- Units: acc raw/16384 g → m/s²; gyro raw/16.384 °/s → rad/s. No timestamps are stored: ``rate_hz``
  (default 58.8 Hz, the data set's own average: 2,111,962 samples in 35,903 s) is a reader option.
- ``side``: that side's thigh IMU is the model input and that side's foot IMU gives the gait events; ``both``
  reads each file as two recordings (ids ``…:left`` / ``…:right``, one session, so a split by recording keeps
  them together). Right-side IMUs are mirrored into the left side's frame (``mirror_right``) so one model
  serves both legs.
- Per-sample activity ids → terrain: 1 walking → level_walking, 3 → stair_ascent, 4 → stair_descent; other
  activities are masked for terrain (``label_terrain`` = "") and kept as ``label_activity``.
- Gait events only where people walk: in samples of ``no_gait_activities`` (default: sitting, sitting down,
  standing up, bicycling, sitting in a car) the foot contact is not trusted (``contact_valid`` false), so no gait
  cycle touching them gives gait-phase labels. Feet move while people sit and stand up, and the detector finds
  "steps" there: in the published files, subject 15's one usable left-leg recording holds no walking at all,
  and 461 of its samples were labelled with a gait phase while its owner sat (docs/data-hugadb.md).
- Label errors: two published recordings, ``HuGaDB_v1_various_03_05`` and ``_03_06``, label as ``going_down``
  eight stair segments that are ascents: a terrain model that never saw subject 03 calls 92 % of their samples
  stair ascent (as on 03's labelled ascents; 94–96 % stair descent on 03's other descents), and the thigh's
  flexion-to-long-axis rotation-rate ratio of each lies in the ascents' range. ``HuGaDB_v1_various_02_00``
  labels as ``walking`` two flights of stairs climbed after its labelled one: in each, both feet rise about
  0.25 m per swing over half a level stride's length (the foot IMU integrated between stances,
  :func:`exotask.api.swing_displacements`), and a model that never saw 02 calls them stair ascent
  (``bench/bench_hugadb_labels.py``, docs/data-hugadb.md). They are read as corrected (``LABEL_FIXES``;
  ``fix_labels: false`` reads the files as published), and the recording notes it.
- Faults: the published ``corrupted_gyro.csv`` (next to the data, or ``corrupted_list``) excludes a recording
  whose chosen thigh or foot gyroscope is listed as corrupted; independently of the list, each recording's
  thigh and foot channels are checked (:func:`exotask.api.find_faults`); faulty stretches are masked and a
  dead or mostly faulty sensor excludes the recording. Every action is noted on the recording.
- Parsed files are cached (``exotask.api.cached``), keyed on path, size and modification time.
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import lzma
import re
import warnings
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from exotask.api import GRAVITY, DataError, DatasetReader, FaultSettings, Recording, apply_faults, cached, find_faults

SENSORS = ("rf", "rs", "rt", "lf", "ls", "lt")
COLUMNS = [f"{kind}_{s}_{ax}" for s in SENSORS for kind in ("acc", "gyro") for ax in "xyz"] + ["EMG_r", "EMG_l", "act"]
ACTIVITIES = {1: "walking", 2: "running", 3: "going_up", 4: "going_down", 5: "sitting", 6: "sitting_down",
              7: "standing_up", 8: "standing", 9: "bicycling", 10: "up_by_elevator", 11: "down_by_elevator",
              12: "sitting_in_car"}
TERRAIN_OF_ACTIVITY = {1: "level_walking", 3: "stair_ascent", 4: "stair_descent"}
ACC_SCALE = GRAVITY / 16384.0
GYRO_SCALE = np.deg2rad(1.0 / 16.384)
NAME = re.compile(r"^HuGaDB_v1_(?P<activity>[a-z_]+?)_(?P<subject>\d+)_(?P<counter>\d+)\.txt(\.xz|\.gz)?$")
LIST_COLUMNS = {"right_foot": "rf", "left_foot": "lf", "right_shin": "rs", "left_shin": "ls",
                "right_thigh": "rt", "left_thigh": "lt"}
PARSER_VERSION = 1
# Right → left reflection across the sensors' x-z plane (y is medio-lateral in HuGaDB's mounting): acc y flips;
# angular rate is a pseudo-vector, so gyro x and z flip and gyro y (flexion/extension) keeps its sign. Measured:
# in walking, the lagged correlation of each left channel with its right counterpart is negative for exactly
# these axes, on the thighs, shins and feet alike (docs/data-hugadb.md).
MIRROR = np.array([1, -1, 1, -1, 1, -1], dtype=np.float64)
@dataclasses.dataclass(frozen=True)
class LabelFix:
    """Samples whose published activity id ``published`` is read as ``corrected``: every such sample of the
    recording, or only those of the file's data rows ``rows`` (``[start, stop)``, 0 the first sample)."""

    published: int
    corrected: int
    rows: tuple[int, int] | None = None


#: activity ids read otherwise, per recording (file name without .txt): published labels that the signals
#: contradict (the module's docstring; the evidence in docs/data-hugadb.md)
LABEL_FIXES: dict[str, tuple[LabelFix, ...]] = {
    "HuGaDB_v1_various_03_05": (LabelFix(4, 3),),  # going_down → going_up
    "HuGaDB_v1_various_03_06": (LabelFix(4, 3),),
    # two flights climbed after the labelled one: from the first rising swing of either foot to the last one's end
    "HuGaDB_v1_various_02_00": (LabelFix(1, 3, (3493, 3849)), LabelFix(1, 3, (4013, 4365))),  # walking → going_up
}


class HugadbOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    side: Literal["left", "right", "both"] = Field(
        default="left", description="thigh IMU input and foot IMU events of this side; both: each file gives two recordings")
    mirror_right: bool = Field(
        default=True, description="reflect right-side IMUs into the left side's frame (acc y, gyro x, gyro z negated)")
    rate_hz: float = Field(default=58.8, gt=0, description="sampling rate (HuGaDB stores no time)")
    corrupted_list: str | None = Field(default=None, description="corrupted_gyro.csv path; default: next to the data")
    use_corrupted_list: bool = Field(default=True, description="exclude recordings whose sensors corrupted_gyro.csv lists")
    faults: FaultSettings = Field(default_factory=FaultSettings, description="the check of every thigh and foot channel for faults")
    activities: list[str] | None = Field(default=None, description="only files of these activities (file-name part)")
    no_gait_activities: list[str] = Field(
        default=["sitting", "sitting_down", "standing_up", "bicycling", "sitting_in_car"],
        description="activities (HuGaDB's names) in whose samples the foot contact is not trusted: gait cycles"
        " touching them give no gait-phase labels (feet move while people sit, and look like steps)")
    fix_labels: bool = Field(
        default=True, description="read the activity labels of the recordings in LABEL_FIXES as corrected (two of"
        " subject 03's stair recordings' ascents are published as going_down, two flights climbed in 02_00 as"
        " walking); false: as published")
    foot_required: bool = Field(
        default=True, description="false: a recording whose foot gyroscope is listed as corrupted or found faulty is"
        " kept without its foot IMU (no gait events, so no gait-phase labels; thigh-only tasks such as terrain and"
        " activity still label it) instead of being excluded")

    @field_validator("no_gait_activities")
    @classmethod
    def _known_activities(cls, names: list[str]) -> list[str]:
        unknown = [n for n in names if n not in ACTIVITIES.values()]
        if unknown:
            raise ValueError(f"unknown activity {unknown[0]!r}; HuGaDB's are {', '.join(ACTIVITIES.values())}")
        return names


def _open_text(path: Path) -> str:
    try:
        if path.name.endswith(".xz"):
            with lzma.open(path, "rt", encoding="utf-8") as f:
                return f.read()
        if path.name.endswith(".gz"):
            with gzip.open(path, "rt", encoding="utf-8") as f:
                return f.read()
        return path.read_text(encoding="utf-8")
    except (OSError, EOFError, lzma.LZMAError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read ({type(exc).__name__}: {exc})") from None


def parse_file(path: Path) -> dict:
    """Header and raw values of one file: ``{"activity_names", "activity_ids", "date", "data" (n, 39) int16}``."""
    text = _open_text(path)
    if not text.strip():
        raise DataError(f"{path}: empty file; expected 4 HuGaDB header lines and data rows")
    parts = text.split("\n", 4)
    if len(parts) < 4 or not parts[0].startswith("#Activity") or not parts[1].startswith("#ActivityID"):
        raise DataError(f"{path} line 1: expected the HuGaDB header (#Activity, #ActivityID, #Date, column names)")
    columns = parts[3].strip().split("\t")
    if columns != COLUMNS:
        if len(columns) != len(COLUMNS):
            raise DataError(f"{path} line 4: expected the {len(COLUMNS)} HuGaDB columns, got {len(columns)}")
        bad = next(i for i, (a, b) in enumerate(zip(columns, COLUMNS)) if a != b)
        raise DataError(f"{path} line 4: column {bad + 1} is {columns[bad]!r}, expected {COLUMNS[bad]!r}")
    body = parts[4] if len(parts) > 4 else ""
    n_lines = body.count("\n") + (0 if body.endswith("\n") or not body else 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            values = np.fromstring(body, dtype=np.int64, sep=" ")  # tabs and newlines are whitespace
        except (DeprecationWarning, ValueError):
            values = None
    if values is None or values.size != n_lines * len(COLUMNS) or n_lines == 0:
        _locate_bad_row(path, body, n_lines)
    data = values.reshape(n_lines, len(COLUMNS))
    # values outside int16 do occur in the published files: they are sensor faults (exotask.api.find_faults), kept as int32
    try:
        ids = [int(v) for v in parts[1].split()[1:]]
    except ValueError:
        raise DataError(f"{path} line 2: #ActivityID must list whole numbers") from None
    return {"activity_names": parts[0].split()[1:], "activity_ids": ids, "date": parts[2].split()[-1],
            "data": data.astype(np.int16 if np.abs(data).max(initial=0) <= 32767 else np.int32)}


def _locate_bad_row(path: Path, body: str, n_lines: int) -> None:
    if n_lines == 0:
        raise DataError(f"{path}: no data rows after the 4 header lines")
    for i, line in enumerate(body.split("\n")):
        if not line.strip():
            if i < n_lines - 1:
                raise DataError(f"{path} line {i + 5}: empty row")
            continue
        cells = line.split("\t")
        if len(cells) != len(COLUMNS):
            what = "truncated row" if i == n_lines - 1 else "wrong number of cells"
            raise DataError(f"{path} line {i + 5}: {what}: expected {len(COLUMNS)} cells, got {len(cells)}")
        for j, c in enumerate(cells):
            try:
                int(c)
            except ValueError:
                raise DataError(f"{path} line {i + 5}, column '{COLUMNS[j]}': expected a whole number, got {c!r}") from None
    raise DataError(f"{path}: could not parse the data rows")


def read_corrupted_list(path: Path) -> dict[str, dict[str, bool]]:
    """``{file name (.txt): {sensor: corrupted}}`` from the published corrupted_gyro.csv."""
    out: dict[str, dict[str, bool]] = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in ["file", *LIST_COLUMNS] if c not in (reader.fieldnames or [])]
        if missing:
            raise DataError(f"{path}: missing column '{missing[0]}' (expected file, {', '.join(LIST_COLUMNS)})")
        for line, row in enumerate(reader, start=2):
            flags = {}
            for col, sensor in LIST_COLUMNS.items():
                v = (row[col] or "").strip()
                if v not in ("Corrupted", "OK", ""):  # the published list leaves one cell empty: not reported
                    raise DataError(f"{path} line {line}, column '{col}': expected Corrupted, OK or empty, got {v!r}")
                if v:
                    flags[sensor] = v == "Corrupted"
            out[row["file"].strip()] = flags
    return out


def base_name(path: Path) -> str:
    name = path.name
    for suffix in (".xz", ".gz"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return name


class HugadbReader(DatasetReader):
    name = "hugadb"
    description = "HuGaDB v1 files as published (.txt, .txt.xz, .txt.gz): thigh IMU input, foot-IMU gait events"
    patterns = ("HuGaDB_v1_*.txt", "HuGaDB_v1_*.txt.xz", "HuGaDB_v1_*.txt.gz")
    Options = HugadbOptions

    def files(self, path: Path) -> list[Path]:
        files = super().files(path)
        if self.options.activities is not None:
            files = [f for f in files if (m := NAME.match(f.name)) and m["activity"] in self.options.activities]
        return files

    def _corrupted(self, path: Path) -> tuple[dict[str, dict[str, bool]], Path | None]:
        if not self.options.use_corrupted_list:
            return {}, None
        if self.options.corrupted_list is not None:
            p = Path(self.options.corrupted_list).expanduser()
            if not p.is_file():
                raise DataError(f"corrupted list {p} does not exist (data.options.corrupted_list)")
            return read_corrupted_list(p), p
        folder = path if path.is_dir() else path.parent
        p = folder / "corrupted_gyro.csv"
        return (read_corrupted_list(p), p) if p.is_file() else ({}, None)

    def read(self, path: Path) -> list[Recording]:
        listed, _ = self._corrupted(path)
        sides = ("left", "right") if self.options.side == "both" else (self.options.side,)
        recs = []
        for f in self.files(path):
            for side in sides:
                rec = self.read_file(f, listed.get(base_name(f)), side)
                if rec is not None:
                    recs.append(rec)
        return recs

    def read_file(self, f: Path, listed: dict[str, bool] | None = None, side: str | None = None) -> Recording | None:
        """One recording of one side (default: the ``side`` option; with ``both``, ids get a ``:left`` /
        ``:right`` suffix and share the file as their session), or None when it is excluded (the reason is in
        ``self.excluded``)."""
        m = NAME.match(f.name)
        if m is None:
            raise DataError(f"{f}: not a HuGaDB v1 file name (HuGaDB_v1_<activity>_<subject>_<nn>.txt[.xz|.gz])")
        side = side or ("left" if self.options.side == "both" else self.options.side)
        parsed = cached("hugadb", f, PARSER_VERSION, lambda: parse_file(f))
        data = parsed["data"]
        thigh, foot = f"{side[0]}t", f"{side[0]}f"
        session = base_name(f).removesuffix(".txt")
        rid = f"{session}:{side}" if self.options.side == "both" else session
        keep_foot, notes = True, []
        if listed and (listed.get(thigh) or listed.get(foot)):
            which = " and ".join(s for s in (thigh, foot) if listed.get(s))
            if listed.get(thigh) or self.options.foot_required:
                self.excluded[rid] = f"excluded: {which} gyroscope listed as corrupted in corrupted_gyro.csv"
                return None
            keep_foot = False
            notes.append(f"{foot} gyroscope listed as corrupted in corrupted_gyro.csv → foot IMU dropped (no gait events)")
        cols = {c: i for i, c in enumerate(COLUMNS)}
        raw_thigh = data[:, [cols[f"{k}_{thigh}_{a}"] for k in ("acc", "gyro") for a in "xyz"]]
        raw_foot = data[:, [cols[f"{k}_{foot}_{a}"] for k in ("acc", "gyro") for a in "xyz"]]
        # each sensor judged on its own (find_faults checks sensors independently): with foot_required false a
        # foot fault that would exclude the recording drops the foot instead
        faults = find_faults({"thigh": raw_thigh}, self.options.rate_hz, self.options.faults)
        if keep_foot:
            foot_faults = find_faults({"foot": raw_foot}, self.options.rate_hz, self.options.faults)
            if foot_faults.exclude and not self.options.foot_required:
                keep_foot = False
                notes.append(f"{'; '.join(foot_faults.exclude).replace('excluded: ', '')} → foot IMU dropped (no gait events)")
            else:
                faults.masks.update(foot_faults.masks)
                faults.found += foot_faults.found
                faults.exclude += foot_faults.exclude
        act = data[:, cols["act"]].astype(np.int64)
        unknown = sorted(set(np.unique(act)) - set(ACTIVITIES))
        if unknown:
            row = int(np.flatnonzero(act == unknown[0])[0])
            raise DataError(f"{f} line {row + 5}, column 'act': unknown activity id {unknown[0]} (expected 1-12)")
        fixes = LABEL_FIXES.get(session, ()) if self.options.fix_labels else ()
        if fixes:
            fixed = act.copy()
            for fix in fixes:
                where = np.zeros(act.size, dtype=bool)
                where[slice(*fix.rows) if fix.rows else slice(None)] = True
                fixed[where & (act == fix.published)] = fix.corrected
            changed = int((fixed != act).sum())
            act = fixed
            if changed:
                kinds = dict.fromkeys(f"{ACTIVITIES[f.published]} → {ACTIVITIES[f.corrected]}" for f in fixes)
                notes.append(f"{changed} samples' activity read as corrected ({', '.join(kinds)}"
                             "; fix_labels: false reads them as published)")
        terrain = np.array([TERRAIN_OF_ACTIVITY.get(int(a), "") for a in range(13)])[act]
        activity = np.array([ACTIVITIES.get(a, "") for a in range(13)])[act]
        flip = MIRROR if side == "right" and self.options.mirror_right else np.ones(6)

        def si(raw: np.ndarray) -> np.ndarray:
            return (np.concatenate([raw[:, :3] * ACC_SCALE, raw[:, 3:] * GYRO_SCALE], axis=1) * flip).astype(np.float32)

        rec = Recording(
            rate=self.options.rate_hz, imu=si(raw_thigh), foot_imu=si(raw_foot) if keep_foot else None,
            labels={"terrain": terrain, "activity": activity}, subject=m["subject"], recording_id=rid, source=str(f),
            session=session, side=side, notes=tuple(notes),
        )
        out = apply_faults(rec, faults, {"thigh": "input", "foot": "contact"} if keep_foot else {"thigh": "input"})
        if out is None:
            self.excluded[rid] = "; ".join(faults.exclude)
            return None
        no_gait = np.isin(activity, self.options.no_gait_activities)
        if keep_foot and no_gait.any():
            valid = ~no_gait if out.contact_valid is None else out.contact_valid & ~no_gait
            out = dataclasses.replace(out, contact_valid=valid)
        return out
