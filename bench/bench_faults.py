"""How exotask's signal-based gyroscope fault detector agrees with HuGaDB's published corrupted_gyro.csv.

    python bench/bench_faults.py [--data ../shared/data/hugadb] [--write results/faults-bench.md]

Per sensor (RF RS RT LF LS LT) and file: listed Corrupted/OK vs detected (any gyroscope sample of that sensor at
the int16 rails, exotask.recordings.faults). Also counts what the detector finds in files the list does not cover.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from exotask_plugins.datasets.hugadb import (  # noqa: E402
    COLUMNS,
    LIST_COLUMNS,
    SENSORS,
    HugadbReader,
    base_name,
    parse_file,
    read_corrupted_list,
)
from report import command, emit, hugadb_arguments  # noqa: E402

from exotask.recordings.cache import cached  # noqa: E402
from exotask.recordings.faults import FaultSettings, find_faults  # noqa: E402


def main() -> None:
    args = hugadb_arguments(__doc__)
    listed = read_corrupted_list(args.data / "corrupted_gyro.csv")
    reader = HugadbReader()
    table = {s: {"TP": 0, "FN": 0, "FP": 0, "TN": 0} for s in SENSORS}
    unlisted = {s: 0 for s in SENSORS}
    unlisted_files = 0
    settings = FaultSettings()
    for f in reader.files(args.data):
        data = cached("hugadb", f, 1, lambda f=f: parse_file(f))["data"]
        raw = {s: data[:, [COLUMNS.index(f"{k}_{s}_{a}") for k in ("acc", "gyro") for a in "xyz"]] for s in SENSORS}
        faults = find_faults(raw, 58.8, settings)
        detected = {s: any(x.sensor == s and x.channel.startswith("gyro") and x.kind in ("gyro at rail", "outside the sensor's range")
                           for x in faults.found) for s in SENSORS}
        flags = listed.get(base_name(f))
        if flags is None:
            unlisted_files += 1
            for s in SENSORS:
                unlisted[s] += detected[s]
            continue
        for s in SENSORS:
            if s not in flags:
                continue
            key = ("TP" if detected[s] else "FN") if flags[s] else ("FP" if detected[s] else "TN")
            table[s][key] += 1
    names = {v: k for k, v in LIST_COLUMNS.items()}
    lines = [f"Measured with `{command()}`" + ":", "",
             "| sensor | listed corrupted, detected | listed corrupted, not detected | listed OK, detected | listed OK, not detected | agreement % | unlisted files with a detected fault |",
             "|---|---|---|---|---|---|---|"]
    for s in SENSORS:
        t = table[s]
        n = sum(t.values())
        lines.append(f"| {names[s]} | {t['TP']} | {t['FN']} | {t['FP']} | {t['TN']} | {100 * (t['TP'] + t['TN']) / max(n, 1):.1f} | {unlisted[s]} of {unlisted_files} |")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
