"""The generic CSV recording format (docs/reference/data-format.md) as a dataset reader."""

from __future__ import annotations

from pathlib import Path

from exotask.api import IMU_CHANNELS, DatasetReader, Recording, read_csv_folder


class CsvReader(DatasetReader):
    name = "csv"
    description = "exotask's generic CSV format: one file per recording (docs/reference/data-format.md)"
    patterns = ("*.csv",)

    @classmethod
    def recognises(cls, file: Path) -> bool:
        """A recording has the IMU columns in its header (other CSV files, e.g. lists, are not recordings)."""
        try:
            with open(file, encoding="utf-8", errors="replace") as f:
                for line in f:
                    if line.startswith("#") or not line.strip():
                        continue
                    return all(c in line for c in IMU_CHANNELS)
        except OSError:
            return False
        return False

    def read(self, path: Path) -> list[Recording]:
        # CSV files of which none is recognised as a recording: read them all (read_csv_folder's default), so that
        # the first names its problem (a missing column) instead of "no recordings"
        return read_csv_folder(path, self.files(path) or None)
