"""The C example (examples/c/exotask_stream.c) builds against onnxruntime's C API header and the shared library the
onnxruntime wheel installs, reads what it needs from the model's metadata, and gives the Python predictor's
outputs, window_ok and counters on a recorded file: lost packets, NaN bursts, stamps going back, a sensor frame.

The header: ``$ORT_INCLUDE_DIR``, else ``examples/c/include`` (``python examples/c/fetch_headers.py`` puts Debian's
there; ``.ci/run`` does). Without a header or a C compiler the tests skip and say which is missing."""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
import onnxruntime  # noqa: E402

from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402

EXAMPLE = Path(__file__).parents[2] / "examples" / "c"
RATE = 50.0


def header_dir() -> Path | None:
    for d in (os.environ.get("ORT_INCLUDE_DIR"), EXAMPLE / "include"):
        if d and (Path(d) / "onnxruntime_c_api.h").is_file():
            return Path(d)
    return None


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    cc = next((c for c in (os.environ.get("CC"), "cc", "gcc", "clang") if c and shutil.which(c)), None)
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) on this machine")
    include = header_dir()
    if include is None:
        pytest.skip("no onnxruntime C API header: set ORT_INCLUDE_DIR or run python examples/c/fetch_headers.py")
    libs = sorted(glob.glob(str(Path(onnxruntime.__file__).parent / "capi" / "libonnxruntime.so.*")))
    if not libs:
        pytest.skip("the onnxruntime package here ships no libonnxruntime.so (not Linux?)")
    build = tmp_path_factory.mktemp("c-build")
    for name in ("libonnxruntime.so", "libonnxruntime.so.1"):  # the wheel's file is named by its full version
        (build / name).symlink_to(libs[-1])
    exe = build / "exotask_stream"
    subprocess.run([cc, "-O2", "-std=c11", "-Wall", "-Wextra", str(EXAMPLE / "exotask_stream.c"), f"-I{include}",
                    f"-L{build}", "-lonnxruntime", f"-Wl,-rpath,{build}", "-lm", "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return exe


def run(exe: Path, model: Path, text: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(exe), str(model)], input=text, capture_output=True, text=True, timeout=120)


def parse(stdout: str) -> tuple[list[str], list[list[str]]]:
    lines = stdout.strip().splitlines()
    return lines[0].split("\t"), [line.split("\t") for line in lines[1:]]


@pytest.fixture(scope="module")
def turned_model(exported, tmp_path_factory) -> Path:
    """The exported two-task model, told that its sensor is mounted turned (x → -y, y → x, z → z for acc and
    gyro, and acc in g): both the JSON metadata the Python predictor reads and the flat strings C reads."""
    import onnx

    _, onnx_path, _ = exported
    model = onnx.load(str(onnx_path))
    props = {p.key: p.value for p in model.metadata_props}
    meta = json.loads(props["exotask"])
    turn = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    meta["input"]["frame"]["acc_matrix"] = (turn * 9.80665).tolist()
    meta["input"]["frame"]["gyro_matrix"] = turn.tolist()
    props["exotask"] = json.dumps(meta)
    props["exotask.frame"] = " ".join(repr(float(v)) for m in (turn * 9.80665, turn) for v in m.ravel())
    del model.metadata_props[:]
    for k, v in props.items():
        model.metadata_props.add(key=k, value=v)
    out = tmp_path_factory.mktemp("turned") / "model.onnx"
    onnx.save_model(model, str(out))
    return out


def a_recorded_walk(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(time stamps, samples) of a 30-s walk of a person the model never saw, as a lossy bus delivers it: 10 %
    random losses, a 0.3-s gap (longer than the 0.2 s that is filled), a NaN burst, a repeated and a backward
    stamp."""
    walk = generate(SynthSettings(subjects=1, terrains=["level_walking", "stair_ascent"], cadences=[100],
                                  seconds=15.0, seed=seed))
    imu = np.concatenate([r.imu for r in walk]).astype(np.float64)
    t = np.arange(len(imu)) / RATE
    rng = np.random.default_rng(seed)
    keep = rng.random(len(imu)) > 0.1
    keep[600:615] = False
    keep[0] = True
    t, imu = t[keep], imu[keep]
    imu[300:304, 2] = np.nan
    imu[500, 4] = np.inf
    t[200] = t[199]  # repeated
    t[400] = t[398]  # backward
    return t, imu


def python_outputs(model: Path, t, imu, frame=None):
    predictor = StreamPredictor(model)
    rows = []
    for i, (ti, x) in enumerate(zip(t, imu)):
        raw = x if frame is None else frame(x)
        out = predictor.update(raw, None if ti is None else float(ti))
        if out is not None:
            rows.append((i, out["gait_phase"], out["terrain"], out["terrain_p"][out["terrain"]], out["window_ok"]))
    return rows, predictor.counts


def csv(t, imu) -> str:
    rows = [(f"{ti:.6f}," if ti is not None else "") + ",".join(f"{v:.7g}" for v in x) for ti, x in zip(t, imu)]
    head = "time," if t[0] is not None else ""
    return head + "acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n" + "\n".join(rows) + "\n"


def assert_same(c_rows, py_rows):
    assert len(c_rows) == len(py_rows)
    d = np.abs(np.array([float(r[1]) for r in c_rows]) - np.array([p[1] for p in py_rows]))
    assert np.minimum(d, 100 - d).max() < 1e-3  # phase is circular: 99.999 % and 0.001 % are neighbours
    assert [int(r[0]) for r in c_rows] == [p[0] for p in py_rows]
    assert [r[2] for r in c_rows] == [p[2] for p in py_rows]
    assert np.allclose([float(r[3]) for r in c_rows], [p[3] for p in py_rows], atol=1e-4)
    assert [r[4] == "1" for r in c_rows] == [p[4] for p in py_rows]


def test_the_c_program_gives_the_python_predictors_outputs_on_a_lossy_time_stamped_walk(program, exported):
    _, onnx_path, _ = exported
    t, imu = a_recorded_walk()
    text = csv(t, np.round(imu, 6))
    samples = np.loadtxt(text.splitlines()[1:], delimiter=",")  # what C reads, to the digit
    py_rows, counts = python_outputs(onnx_path, samples[:, 0], samples[:, 1:])
    done = run(program, onnx_path, text)
    assert done.returncode == 0, done.stderr
    header, c_rows = parse(done.stdout)
    assert header == ["sample", "gait_phase", "terrain", "terrain_p", "window_ok"]
    assert_same(c_rows, py_rows)
    ok = [r[4] == "1" for r in c_rows]
    assert not all(ok) and sum(ok) > 0.8 * len(ok)  # the NaN burst and the long gap were seen, and passed
    said = done.stderr.split()
    for name in ("received", "lost", "filled", "masked", "dropped"):
        assert int(said[said.index(name) + 1]) == counts[name], name
    assert counts["dropped"] == 2 and counts["masked"] > 0 and counts["filled"] > 0


def test_without_time_stamps_each_line_is_the_next_sample_of_the_models_grid(program, exported):
    _, onnx_path, _ = exported
    t, imu = a_recorded_walk(seed=5)
    imu = np.round(imu[:400], 6)
    py_rows, _ = python_outputs(onnx_path, [None] * len(imu), imu)
    done = run(program, onnx_path, csv([None] * len(imu), imu))
    assert done.returncode == 0, done.stderr
    assert_same(parse(done.stdout)[1], py_rows)


def test_samples_in_the_sensors_own_frame_are_turned_by_the_models_frame_matrices(program, turned_model):
    t, imu = a_recorded_walk(seed=7)
    turn = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    # the sensor's own samples: what, turned by the model's matrices, is the walk (acc in g)
    with np.errstate(invalid="ignore"):  # the NaN burst stays a NaN burst
        raw = np.concatenate([imu[:, :3] @ turn / 9.80665, imu[:, 3:] @ turn], axis=1)
    raw = np.round(raw, 7)
    py_rows, _ = python_outputs(turned_model, t, raw)
    done = run(program, turned_model, csv(np.round(t, 6), raw))
    assert done.returncode == 0, done.stderr
    assert_same(parse(done.stdout)[1], py_rows)


def test_lines_it_cannot_read_are_dropped_and_counted_not_a_stop(program, exported):
    _, onnx_path, _ = exported
    t, imu = a_recorded_walk()
    lines = csv(t[:200], imu[:200]).splitlines()
    lines[120] = "1.0,2.0,oops"
    lines[150] = "1,2,3"
    done = run(program, onnx_path, "\n".join(lines) + "\n")
    assert done.returncode == 0, done.stderr
    assert "unreadable lines 2" in done.stderr
    assert len(parse(done.stdout)[1]) > 50


def test_a_file_that_is_not_an_exotask_model_is_one_line_and_a_non_zero_exit(program, tmp_path, exported):
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not a model")
    done = run(program, junk, "")
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and str(junk) in done.stderr
    import onnx

    _, onnx_path, _ = exported
    bare = onnx.load(str(onnx_path))
    del bare.metadata_props[:]
    onnx.save_model(bare, str(tmp_path / "bare.onnx"))
    done = run(program, tmp_path / "bare.onnx", "")
    assert done.returncode == 2 and "exotask export" in done.stderr and done.stderr.count("\n") == 1


def test_a_stream_at_another_rate_is_refused_at_its_first_window_naming_both_rates(program, exported):
    _, onnx_path, _ = exported
    t, imu = a_recorded_walk()
    done = run(program, onnx_path, csv(np.arange(len(imu)) / 100.0, imu))
    assert done.returncode == 3
    assert "100 Hz" in done.stderr and "50 Hz" in done.stderr
