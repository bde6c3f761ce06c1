"""The CSV and HuGaDB readers cannot be broken: random truncations, garbage cells, NaN/inf, wrong encodings, empty
files, times that go back and axis maps that are neither rotations nor mirrors each give one line naming the file
(and the line and column where there is one), exit 2, no traceback, nothing written: property-based, derandomized."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exotask.testing import run

SETTINGS = settings(derandomize=True, max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
HEADER = "time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,label_terrain"
N = 120


def csv_rows() -> list[str]:
    t = np.arange(N) / 50.0
    return [f"{ti:.4f},{0.3 * np.sin(ti):.4f},0.1,9.8,{np.sin(3 * ti):.4f},0.05,0.02,level_walking" for ti in t]


def inspect(folder: Path, *extra: str):
    before = sorted(p.name for p in folder.parent.iterdir())
    done = run("data", "inspect", str(folder), *extra)
    assert sorted(p.name for p in folder.parent.iterdir()) == before  # nothing written
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout
    if done.returncode != 0:
        err = done.stderr.strip()
        assert done.returncode == 2 and err.startswith("error:") and "\n" not in err, done.stderr
    return done


def check_csv(text_or_bytes, *extra: str, where: tuple[int, str] | None = None):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "data"
        folder.mkdir()
        path = folder / "walk.csv"
        if isinstance(text_or_bytes, bytes):
            path.write_bytes(text_or_bytes)
        else:
            path.write_text(text_or_bytes)
        done = inspect(folder, *extra)
        if done.returncode != 0 and "data.options" not in done.stderr:
            assert str(path) in done.stderr, done.stderr
        if where is not None:
            line, column = where
            assert done.returncode == 2 and f"line {line}, column '{column}'" in done.stderr, done.stderr
        return done


@SETTINGS
@given(cut=st.integers(min_value=0, max_value=len(HEADER) + 1 + 40 * N))
def test_a_csv_cut_anywhere_reads_or_is_one_line(cut):
    text = HEADER + "\n" + "\n".join(csv_rows()) + "\n"
    check_csv(text[:cut])


@SETTINGS
@given(row=st.integers(0, N - 1), col=st.integers(0, 6),
       bad=st.sampled_from(["nan", "inf", "-inf", "abc", "1.2.3", "", "0x1F", "--1"]))
def test_a_garbage_cell_names_its_line_and_column(row, col, bad):
    rows = [r.split(",") for r in csv_rows()]
    rows[row][col] = bad
    if col == 0 and bad in ("nan", "inf", "-inf"):
        expected = (row + 2, "time")
    else:
        expected = (row + 2, HEADER.split(",")[col])
    check_csv(HEADER + "\n" + "\n".join(",".join(r) for r in rows) + "\n", where=expected)


@SETTINGS
@given(row=st.integers(1, N - 1), back=st.floats(0.03, 5.0))
def test_a_time_that_goes_back_names_its_line(row, back):
    rows = [r.split(",") for r in csv_rows()]
    rows[row][0] = f"{float(rows[row - 1][0]) - back:.4f}"
    done = check_csv(HEADER + "\n" + "\n".join(",".join(r) for r in rows) + "\n")
    assert done.returncode == 2 and f"line {row + 2}, column 'time': time goes back" in done.stderr, done.stderr


@SETTINGS
@given(encoding=st.sampled_from(["utf-16", "utf-16-le", "utf-16-be", "utf-32", "latin-1", "cp1252"]))
def test_wrong_encodings_say_so(encoding):
    text = "# subject: Jürgen\n" + HEADER + "\n" + "\n".join(csv_rows()) + "\n"
    done = check_csv(text.encode(encoding))
    assert done.returncode == 2 and ("UTF-16" in done.stderr or "UTF-8" in done.stderr), done.stderr


@SETTINGS
@given(content=st.sampled_from([b"", b"\n\n", b"# rate_hz: 50\n", HEADER.encode(), b"\x00" * 64, b"\xef\xbb\xbf"]))
def test_empty_and_header_only_files_are_one_line(content):
    assert check_csv(content).returncode == 2


@SETTINGS
@given(axes=st.one_of(
    st.lists(st.sampled_from(["x", "y", "z", "-x", "w", "xy", "+y", "1"]), min_size=0, max_size=4),
    st.lists(st.lists(st.floats(-2, 2, allow_nan=False), min_size=3, max_size=3), min_size=3, max_size=3)))
def test_an_axis_map_must_be_a_rotation_or_a_mirror(axes):
    text = "[" + ",".join("[" + ",".join(f"{v:.3f}" for v in a) + "]" if isinstance(a, list) else a for a in axes) + "]"
    done = check_csv(HEADER + "\n" + "\n".join(csv_rows()) + "\n", "-o", f"axes={text}")
    m = None
    if axes and all(isinstance(a, list) for a in axes):
        m = np.array([[float(f"{v:.3f}") for v in a] for a in axes])
    valid = (m is not None and np.abs(m @ m.T - np.eye(3)).max() <= 1e-3) or (
        len(axes) == 3 and all(isinstance(a, str) for a in axes)
        and sorted(a.strip("+-") for a in axes) == ["x", "y", "z"] and all(a.strip("+-") in "xyz" and len(a.strip("+-")) == 1 for a in axes))
    assert (done.returncode == 0) == valid, (axes, done.stderr)
    if not valid:
        assert "data.options.axes" in done.stderr, done.stderr


COLUMNS = ([f"{k}_{s}_{a}" for s in ("rf", "rs", "rt", "lf", "ls", "lt") for k in ("acc", "gyro") for a in "xyz"]
           + ["EMG_r", "EMG_l", "act"])


def hugadb_text() -> str:
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(N):
        cells = [int(v) for v in rng.normal(0, 300, 36)]
        for s in range(6):  # acc z of every sensor about 1 g in counts
            cells[s * 6 + 2] = 16384 + int(rng.normal(0, 50))
        rows.append("\t".join(str(c) for c in cells + [100, 100, 1]))
    return "#Activity\twalking\n#ActivityID\t1\n#Date\t2017-01-01\n" + "\t".join(COLUMNS) + "\n" + "\n".join(rows) + "\n"


def check_hugadb(data: bytes, name: str = "HuGaDB_v1_walking_01_00.txt"):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "data"
        folder.mkdir()
        (folder / name).write_bytes(data)
        done = inspect(folder, "--format", "hugadb")
        if done.returncode != 0:
            assert name in done.stderr, done.stderr
        return done


@SETTINGS
@given(cut=st.integers(0, 40 * 39 * N))
def test_a_hugadb_file_cut_anywhere_reads_or_is_one_line(cut):
    check_hugadb(hugadb_text().encode()[:cut])


@SETTINGS
@given(row=st.integers(0, N - 1), col=st.integers(0, 38), bad=st.sampled_from(["nan", "1.5", "x", "", "inf"]))
def test_a_garbage_hugadb_cell_names_its_line(row, col, bad):
    lines = hugadb_text().split("\n")
    cells = lines[4 + row].split("\t")
    cells[col] = bad
    lines[4 + row] = "\t".join(cells)
    done = check_hugadb("\n".join(lines).encode())
    assert done.returncode == 2 and f"line {row + 5}" in done.stderr, done.stderr


@SETTINGS
@given(encoding=st.sampled_from(["utf-16", "utf-32"]), compress=st.sampled_from(["", ".xz", ".gz"]))
def test_a_hugadb_file_in_a_wrong_encoding_or_a_broken_archive_is_one_line(encoding, compress):
    import gzip
    import lzma

    data = hugadb_text().encode(encoding)
    if compress == ".xz":
        data = lzma.compress(data)[:-20]
    elif compress == ".gz":
        data = gzip.compress(data)[:-20]
    assert check_hugadb(data, "HuGaDB_v1_walking_01_00.txt" + compress).returncode == 2
