"""The table of bad inputs (docs/reliability.md): every row is a case here, run through the command line as a user
types it; each must fail with the row's exact one-line error and exit code, without a traceback, and leave nothing
behind (the folder holds exactly what the case put there).

``python -m tests.e2e.test_bad_inputs --write`` rewrites the table in docs/reliability.md from these cases and the
errors they give now; ``test_the_documented_table_is_the_one_the_suite_checks`` keeps the two equal.
"""

from __future__ import annotations

import lzma
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch
import yaml

from exotask.testing import run
from tests.helpers import FIXTURE_MODULES, PLUGINS, ROOT

pytestmark = pytest.mark.e2e

DOC = ROOT / "docs" / "reliability.md"
SYNTH = dict(subjects=2, cadences=[100], seconds=8.0, seed=3)
HEADER = "time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,fsr_heel,fsr_toe,label_terrain"


@dataclass
class Case:
    id: str
    area: str
    what: str  # the input, as the table says it
    build: Callable[[Setup], list[str]]  # prepares the inputs in the case's folder, returns the command's arguments
    plugins: tuple[str, ...] = ()  # fixture plugin folders on the path
    interrupt: Callable | None = None  # (monkeypatch) -> None: simulates a Ctrl-C (or a refusal) at a point of the command
    kept: tuple[str, ...] = ()  # what the command rightly leaves (an interrupted fit's resumable state)


class Setup:
    """The case's folder and what a case needs to build its inputs."""

    def __init__(self, root: Path, ckpt: Path, recordings: Path):
        self.root, self.ckpt, self.recordings = root, ckpt, recordings

    def csv(self, name: str = "a.csv", rows: list[str] | None = None, header: str = HEADER, meta: str = "# rate_hz: 50\n",
            n: int = 600) -> Path:
        """A valid recording (copied from the synthetic set) with the given rows/header swapped in."""
        folder = self.root / "data"
        folder.mkdir(exist_ok=True)
        path = folder / name
        path.write_text(meta + header + "\n" + "\n".join(rows if rows is not None else self.body(n)) + "\n")
        return path

    def body(self, n: int = 600) -> list[str]:
        """The first ``n`` data rows of a valid synthetic recording."""
        src = sorted(self.recordings.glob("*.csv"))[0].read_text().splitlines()
        return [l for l in src if not l.startswith("#")][1:n + 1]

    def yaml(self, text: str, name: str = "bad.yaml") -> Path:
        path = self.root / name
        path.write_text(text)
        return path

    def fit(self, *extra: str, task: str = "gait_phase") -> list[str]:
        """``exotask fit`` of ``task``, one epoch, on a small synthetic set (or on ``extra``'s data or config)."""
        config = [] if "--config" in extra else ["--config", str(self.yaml(yaml.safe_dump(
            {"data": {"synth": SYNTH}, "pipeline": {"stride": 8}, "train": {"batch_size": 64}}), "small.yaml"))]
        return ["fit", "--tasks", task, "--epochs", "1", "--out", str(self.root / "run"), *config, *extra]


def _set_cell(rows: list[str], row: int, col: int, value: str) -> list[str]:
    cells = rows[row].split(",")
    cells[col] = value
    return rows[:row] + [",".join(cells)] + rows[row + 1:]


def _fit_data(s: Setup, *extra: str) -> list[str]:
    return s.fit("--data", str(s.root / "data"), *extra)


def _no_contact(s: Setup) -> list[str]:
    rows = [",".join(r.split(",")[:7] + ["0", "0", r.split(",")[9]]) for r in s.body()]
    s.csv(rows=rows)
    return _fit_data(s)


def _all_labels_empty(s: Setup) -> list[str]:
    s.csv(rows=[",".join(r.split(",")[:9] + [""]) for r in s.body()])
    return s.fit("--data", str(s.root / "data"), task="terrain")


def _unknown_terrain(s: Setup) -> list[str]:
    s.csv(rows=[",".join(r.split(",")[:9] + ["stairs"]) for r in s.body()])
    return s.fit("--data", str(s.root / "data"), task="terrain")


def _utf16(s: Setup) -> list[str]:
    path = s.csv()
    path.write_bytes(path.read_text().encode("utf-16"))
    return _fit_data(s)


def _acc_in_g(s: Setup) -> list[str]:
    rows = [",".join([r.split(",")[0]] + [f"{float(v) / 9.80665:.5f}" for v in r.split(",")[1:4]] + r.split(",")[4:])
            for r in s.body()]
    still = [",".join([f"{12 + i / 50:.4f}", "0", "0", "1.0", "0", "0", "0", "0", "0", ""]) for i in range(100)]
    s.csv(rows=rows + still)  # a walk, then 2 s standing still: the accelerometer reads 1 (g), not 9.81
    return _fit_data(s)


def _hugadb_truncated(s: Setup) -> list[str]:
    folder = s.root / "data"
    folder.mkdir()
    text = "\n".join(["#Activity\twalking"] + ["\t".join(["0"] * 39) for _ in range(50)]) + "\n"
    blob = lzma.compress(text.encode())
    (folder / "HuGaDB_v1_walking_01_00.txt.xz").write_bytes(blob[: len(blob) // 2])
    return s.fit("--data", str(folder), "--format", "hugadb")


def _huge(s: Setup) -> list[str]:
    path = s.csv()
    with open(path, "r+b") as f:
        f.truncate(3 * 2**30)  # sparse: 3 GiB on paper, nothing on disk
    return _fit_data(s)


def _binary(s: Setup) -> list[str]:
    folder = s.root / "data"
    folder.mkdir()
    (folder / "a.csv").write_bytes(b"\xff\xfe\x00garbage\x00" * 100)
    return _fit_data(s)


def _foreign_ckpt(s: Setup) -> list[str]:
    path = s.root / "foreign.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, path)
    return ["evaluate", "--ckpt", str(path)]


def _payload_ckpt(s: Setup) -> list[str]:
    path = s.root / "evil.ckpt"
    torch.save({"exotask": {}, "x": _Payload(str(s.root / "pwned"))}, path)
    return ["evaluate", "--ckpt", str(path)]


class _Payload:
    def __init__(self, target: str):
        self.target = target

    def __reduce__(self):
        return (os.system, (f"touch {self.target}",))


def _version_ckpt(s: Setup) -> list[str]:
    ckpt = torch.load(s.ckpt, map_location="cpu", weights_only=True)
    ckpt["exotask"]["format_version"] = 99
    path = s.root / "future.ckpt"
    torch.save(ckpt, path)
    return ["evaluate", "--ckpt", str(path)]


def _missing_plugin_ckpt(s: Setup) -> list[str]:
    ckpt = torch.load(s.ckpt, map_location="cpu", weights_only=True)
    meta = ckpt["exotask"]
    rec = meta["tasks"].pop("gait_phase")
    meta["tasks"]["stance"] = {**rec, "name": "stance", "distribution": "exotask-demo-stance", "version": "0.1.0"}
    ckpt["state_dict"] = {k.replace("heads.gait_phase", "heads.stance"): v for k, v in ckpt["state_dict"].items()}
    path = s.root / "stance.ckpt"
    torch.save(ckpt, path)
    return ["evaluate", "--ckpt", str(path)]


def _truncated_ckpt(s: Setup) -> list[str]:
    path = s.root / "cut.ckpt"
    path.write_bytes(s.ckpt.read_bytes()[:4000])
    return ["evaluate", "--ckpt", str(path)]


def _existing_out(s: Setup) -> list[str]:
    (s.root / "run").mkdir()
    (s.root / "run" / "mine.txt").write_text("keep me")
    return s.fit()


def _ctrl_c_export(monkeypatch) -> None:
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(torch.onnx, "export", interrupted)


def _ctrl_c_transfer(monkeypatch) -> None:
    from exotask.workflows import trainer

    def interrupted(self, trainer, pl_module, batch, batch_idx):
        raise KeyboardInterrupt

    monkeypatch.setattr(trainer.EpochLine, "on_train_batch_start", interrupted, raising=False)


def _no_permission(monkeypatch) -> None:  # simulated: the tests run as root, who may write anywhere
    real = os.mkdir

    def refuse(path, *a, **k):
        if Path(path).name.startswith("run"):
            raise PermissionError(13, "Permission denied", str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", refuse)


def _disk_full(monkeypatch) -> None:  # not a Ctrl-C: the file system refuses the final write
    from exotask import fileio

    real = fileio.atomic_write_bytes

    def full(path, data):
        if str(path).endswith("metrics.json"):
            raise OSError(28, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(fileio, "atomic_write_bytes", full)


CASES: list[Case] = [
    # -- recordings -------------------------------------------------------------------------------------------
    Case("nan", "recording", "a gyroscope cell `nan`",
         lambda s: (s.csv(rows=_set_cell(s.body(), 3, 4, "nan")), _fit_data(s))[1]),
    Case("inf", "recording", "an accelerometer cell `inf`",
         lambda s: (s.csv(rows=_set_cell(s.body(), 10, 1, "inf")), _fit_data(s))[1]),
    Case("text-cell", "recording", "a cell that is not a number",
         lambda s: (s.csv(rows=_set_cell(s.body(), 0, 6, "x")), _fit_data(s))[1]),
    Case("missing-column", "recording", "a header without `gyro_z` (format detected)",
         lambda s: (s.csv(header=HEADER.replace("gyro_z,", ""),
                          rows=[",".join(r.split(",")[:6] + r.split(",")[7:]) for r in s.body()]), _fit_data(s))[1]),
    Case("missing-column-csv", "recording", "the same with `--format csv`",
         lambda s: (s.csv(header=HEADER.replace("gyro_z,", ""),
                          rows=[",".join(r.split(",")[:6] + r.split(",")[7:]) for r in s.body()]),
                    _fit_data(s, "--format", "csv"))[1]),
    Case("extra-column", "recording", "an extra column (`temperature`): ignored, as documented; no error",
         lambda s: (s.csv(header=HEADER + ",temperature", rows=[r + ",21.5" for r in s.body()]),
                    ["data", "inspect", str(s.root / "data")])[1]),
    Case("short-row", "recording", "a row with a cell missing",
         lambda s: (s.csv(rows=s.body()[:5] + [",".join(s.body()[5].split(",")[:-1])] + s.body()[6:]), _fit_data(s))[1]),
    Case("time-backwards", "recording", "time going backwards",
         lambda s: (s.csv(meta="", rows=_set_cell(s.body(), 4, 0, "0.02")), _fit_data(s))[1]),
    Case("rate-varies", "recording", "time steps that vary (a jittery clock): resampled by time, with a note; no error",
         lambda s: (s.csv(meta="", rows=[",".join([f"{i * 0.02 + (0.007 if i % 2 else 0):.4f}"] + r.split(",")[1:])
                                          for i, r in enumerate(s.body())]), ["data", "inspect", str(s.root / "data")])[1]),
    Case("rate-mismatch", "recording", "`# rate_hz: 100` over a time column at 50 Hz",
         lambda s: (s.csv(meta="# rate_hz: 100\n"), _fit_data(s))[1]),
    Case("too-short", "recording", "a recording shorter than one window",
         lambda s: (s.csv(n=40), _fit_data(s))[1]),
    Case("no-contact", "recording", "heel and toe pressure all zero (no foot contacts)", _no_contact),
    Case("labels-empty", "recording", "`label_terrain` empty everywhere (terrain task)", _all_labels_empty),
    Case("labels-unknown", "recording", "terrain names that are not the task's classes", _unknown_terrain),
    Case("empty-folder", "recording", "an empty data folder",
         lambda s: ((s.root / "data").mkdir(), _fit_data(s))[1]),
    Case("no-folder", "recording", "a data folder that does not exist",
         lambda s: s.fit("--data", str(s.root / "nowhere"))),
    Case("binary", "recording", "a `.csv` file that is not text", _binary),
    Case("utf-16", "recording", "a CSV saved as UTF-16 by a spreadsheet", _utf16),
    Case("acc-in-g", "recording", "an accelerometer in g read as m/s² (a still sensor reads 1)", _acc_in_g),
    Case("axes-not-rotation", "recording", "an axis map that is neither a rotation nor a mirror (`-o axes=[x,x,y]`)",
         lambda s: (s.csv(), _fit_data(s, "-o", "axes=[x,x,y]"))[1]),
    Case("xz-truncated", "recording", "a truncated `.txt.xz` HuGaDB file", _hugadb_truncated),
    Case("huge", "recording", "a 3 GiB recording file", _huge),
    # -- configs ----------------------------------------------------------------------------------------------
    Case("unknown-field", "config", "an unknown field (`train.epoch`)",
         lambda s: s.fit("--config", str(s.yaml("train: {epoch: 3}\n")))),
    Case("wrong-type", "config", "a wrong type (`train.epochs: ten`)",
         lambda s: s.fit("--config", str(s.yaml("train: {epochs: ten}\n")))),
    Case("impossible", "config", "an impossible value (`train.lr: -1`)",
         lambda s: s.fit("--config", str(s.yaml("train: {lr: -1}\n")))),
    Case("bad-yaml", "config", "a file that is not YAML",
         lambda s: s.fit("--config", str(s.yaml("train: {epochs: 3\n")))),
    Case("no-config", "config", "a config file that does not exist",
         lambda s: s.fit("--config", str(s.root / "none.yaml"))),
    Case("unknown-task", "config", "an unknown task (`--tasks gait_phse`)",
         lambda s: s.fit(task="gait_phse")),
    Case("unknown-block", "config", "a task attached to a block the backbone lacks",
         lambda s: s.fit("--config", str(s.yaml("tasks: {gait_phase: {attach: block12}}\n")))),
    Case("epochs-zero", "config", "`--epochs 0`",
         lambda s: s.fit("--epochs", "0")),
    Case("strategy", "config", "an unknown strategy (`--strategy fsdp`)",
         lambda s: s.fit("--strategy", "fsdp")),
    # -- checkpoints ------------------------------------------------------------------------------------------
    Case("ckpt-corrupt", "checkpoint", "a file that is not a checkpoint (a README)",
         lambda s: ["evaluate", "--ckpt", str(ROOT / "README.md")]),
    Case("ckpt-truncated", "checkpoint", "a checkpoint cut short", _truncated_ckpt),
    Case("ckpt-foreign", "checkpoint", "another program's torch checkpoint", _foreign_ckpt),
    Case("ckpt-payload", "checkpoint", "a checkpoint with a pickle payload that would run a command", _payload_ckpt),
    Case("ckpt-version", "checkpoint", "a checkpoint of an unknown format version", _version_ckpt),
    Case("ckpt-plugin", "checkpoint", "a checkpoint of a task whose plugin is not installed", _missing_plugin_ckpt),
    Case("ckpt-missing", "checkpoint", "a checkpoint path that does not exist",
         lambda s: ["evaluate", "--ckpt", str(s.root / "none.ckpt")]),
    # -- plugins ----------------------------------------------------------------------------------------------
    Case("plugin-import", "plugin", "a plugin whose import fails, asked for",
         lambda s: s.fit(task="broken_task"), plugins=("broken",)),
    Case("plugin-contract", "plugin", "an entry point that is not a Task (contract breach), asked for",
         lambda s: s.fit(task="not_a_task"), plugins=("broken",)),
    Case("plugin-duplicate", "plugin", "two distributions claiming one task name",
         lambda s: s.fit(task="stance"), plugins=("demo", "dupe")),
    Case("plugin-labels", "plugin", "a plugin that raises inside `labels` during a fit",
         lambda s: s.fit(task="raise_labels"),
         plugins=("raising",)),
    Case("plugin-loss", "plugin", "a plugin that raises inside `loss` during a fit",
         lambda s: s.fit(task="raise_loss"),
         plugins=("raising",)),
    # -- file system ------------------------------------------------------------------------------------------
    Case("out-exists", "file system", "an existing, non-empty `--out`", _existing_out),
    Case("no-permission", "file system", "an `--out` in a folder without write permission (simulated)",
         lambda s: s.fit(), interrupt=_no_permission),
    Case("disk-full", "file system", "the disk fills while the run folder is written (simulated)",
         lambda s: s.fit(), interrupt=_disk_full, kept=("run.partial",)),
    # -- interruption -----------------------------------------------------------------------------------------
    Case("ctrl-c-transfer", "interruption", "Ctrl-C during `exotask transfer` (simulated in a batch)",
         lambda s: ["transfer", "--from", str(s.ckpt), "--task", "terrain", "--train-cycles", "2", "--out",
                    str(s.root / "run")], interrupt=_ctrl_c_transfer),
    Case("ctrl-c-export", "interruption", "Ctrl-C during `exotask export` (simulated in the ONNX export)",
         lambda s: ["export", "--ckpt", str(s.ckpt), "--out", str(s.root / "model.onnx")],
         interrupt=_ctrl_c_export),
]

#: what each case gives: the exit code and the exact stderr line (`python -m tests.e2e.test_bad_inputs` prints them now)
EXPECTED: dict[str, tuple[int, str]] = {
    'nan': (2, "error: <tmp>/data/a.csv line 6, column 'gyro_x': expected a finite number, got 'nan'"),
    'inf': (2, "error: <tmp>/data/a.csv line 13, column 'acc_x': expected a finite number, got 'inf'"),
    'text-cell': (2, "error: <tmp>/data/a.csv line 3, column 'gyro_z': expected a number, got 'x'"),
    'missing-column': (2, "error: <tmp>/data/a.csv: missing column 'gyro_z'; required: acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z (docs/reference/data-format.md)"),
    'missing-column-csv': (2, "error: <tmp>/data/a.csv: missing column 'gyro_z'; required: acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z (docs/reference/data-format.md)"),
    'extra-column': (0, ''),
    'short-row': (2, 'error: <tmp>/data/a.csv line 8: expected 10 cells (as in the header), got 9'),
    'time-backwards': (2, "error: <tmp>/data/a.csv line 6, column 'time': time goes back, 0.02 after 0.060000 (time must increase)"),
    'rate-varies': (0, ''),
    'rate-mismatch': (2, "error: <tmp>/data/a.csv: '# rate_hz: 100' disagrees with the time column (50 Hz)"),
    'too-short': (2, 'error: <tmp>/data/a.csv: 40 samples (0.80 s) is shorter than one window (1.7 s)'),
    'no-contact': (2, "error: task 'gait_phase' has no labelled samples in the data: its label function marked every sample invalid"),
    'labels-empty': (2, "error: task 'terrain' has no labelled samples in the data: its label function marked every sample invalid (classes: level_walking, stair_ascent, stair_descent; column label_terrain holds no values)"),
    'labels-unknown': (2, "error: task 'terrain' has no labelled samples in the data: its label function marked every sample invalid (classes: level_walking, stair_ascent, stair_descent; column label_terrain holds only stairs)"),
    'empty-folder': (2, 'error: <tmp>/data: no recordings of a known format; formats: csv (*.csv), hugadb (HuGaDB_v1_*.txt, HuGaDB_v1_*.txt.xz, HuGaDB_v1_*.txt.gz)'),
    'no-folder': (2, 'error: data folder <tmp>/nowhere does not exist'),
    'binary': (2, 'error: <tmp>/data/a.csv: not a text file (binary data); a recording is CSV text in UTF-8'),
    'utf-16': (2, "error: <tmp>/data/a.csv: the file is UTF-16 encoded; save it as UTF-8 (e.g. 'CSV UTF-8' in a spreadsheet)"),
    'acc-in-g': (2, "error: <tmp>/data/a.csv: the thigh IMU's accelerometer reads 1 while still, expected gravity (9.81 m/s²); if it reports g or counts, pass -o acc_unit=g (or acc_unit=counts with acc_scale)"),
    'axes-not-rotation': (2, "error: <tmp>/small.yaml: data.options.axes: Value error, axes ['x', 'x', 'y'] name a sensor axis twice; each of x, y, z once (e.g. [-x, z, y])"),
    'xz-truncated': (2, 'error: <tmp>/data/HuGaDB_v1_walking_01_00.txt.xz: cannot read (EOFError: Compressed file ended before the end-of-stream marker was reached)'),
    'huge': (2, 'error: <tmp>/data/a.csv: 3.0 GiB; a recording is read into memory whole, and files over 1 GiB (days of samples) are refused: split it into several recordings'),
    'unknown-field': (2, "error: <tmp>/bad.yaml: unknown field 'train.epoch'; allowed: accelerator, augment, balance, batch_size, checkpoint, devices, epochs, loggers, lr, num_nodes, num_workers, optimizer, precision, schedule, strategy, weight_decay, weighting"),
    'wrong-type': (2, "error: <tmp>/bad.yaml: train.epochs: Input should be a valid integer, unable to parse string as an integer (got 'ten')"),
    'impossible': (2, 'error: <tmp>/bad.yaml: train.lr: Input should be greater than 0 (got -1)'),
    'bad-yaml': (2, "error: <tmp>/bad.yaml line 2: not valid YAML (expected ',' or '}', but got '<stream end>')"),
    'no-config': (2, 'error: config file <tmp>/none.yaml does not exist'),
    'unknown-task': (2, "error: unknown task 'gait_phse' in entry-point group 'exotask.tasks'; known: activity, gait_phase, terrain; did you mean gait_phase? (see docs/how-to/write-a-task-plugin.md)"),
    'unknown-block': (2, "error: task 'gait_phase' attaches to 'block12', but the backbone has input, block1…block9; did you mean block2 or block1?"),
    'epochs-zero': (2, "error: Invalid value for '--epochs': Input should be greater than or equal to 1 (see `exotask fit --help`)"),
    'strategy': (2, "error: <tmp>/small.yaml: train.strategy: Input should be 'auto', 'ddp' or 'ddp_spawn' (got 'fsdp')"),
    'ckpt-corrupt': (2, 'error: <repo>/README.md: not a readable checkpoint (not a file written by torch.save (exotask checkpoints are written by `exotask fit` and `exotask transfer`))'),
    'ckpt-truncated': (2, 'error: <tmp>/cut.ckpt: not a readable checkpoint (truncated or damaged file)'),
    'ckpt-foreign': (2, "error: <tmp>/foreign.ckpt: not an exotask checkpoint (no 'exotask' description; made by `exotask fit`?)"),
    'ckpt-payload': (2, 'error: <tmp>/evil.ckpt: not a readable checkpoint (it holds Python objects that are not plain data and could run code when loaded; exotask only loads checkpoints as plain data (weights_only))'),
    'ckpt-version': (2, 'error: <tmp>/future.ckpt: checkpoint format version 99 is newer than this exotask (0.2.0) reads (≤ 1); upgrade exotask'),
    'ckpt-plugin': (2, "error: <tmp>/stance.ckpt needs task 'stance' from the distribution exotask-demo-stance 0.1.0 (pip install exotask-demo-stance), which is not usable here: unknown task 'stance' in entry-point group 'exotask.tasks'; known: activity, gait_phase, terrain (see docs/how-to/write-a-task-plugin.md)"),
    'ckpt-missing': (2, 'error: checkpoint <tmp>/none.ckpt does not exist'),
    'plugin-import': (2, "error: task 'broken_task' from exotask-broken 0.3.0 is broken: import failed: ModuleNotFoundError: No module named 'this_module_does_not_exist'"),
    'plugin-contract': (2, "error: task 'not_a_task' from exotask-broken 0.3.0 is broken: entry point must name a subclass of exotask.api.Task, got json.dumps"),
    'plugin-duplicate': (2, "error: task 'stance' is claimed by both exotask-dupe 0.2.0 (exotask_dupe_stance:StanceTask) and exotask-demo-stance 0.1.0 (exotask_demo_stance:StanceTask); uninstall one of them"),
    'plugin-labels': (2, "error: task 'raise_labels' (exotask_raising_mod.RaiseInLabels) raised ValueError in labels() on synthetic:S01_level_walking_100: cannot label S01_level_walking_100; the plugin is at fault: fix or update it"),
    'plugin-loss': (2, "error: task 'raise_loss' (exotask_raising_mod.RaiseInLoss) raised RuntimeError in loss(): shape mismatch in my loss; the plugin is at fault: fix or update it"),
    'out-exists': (2, 'error: output folder <tmp>/run already exists; choose another --out'),
    'no-permission': (74, 'error: <tmp>/run.partial: Permission denied; nothing was written'),
    'disk-full': (74, 'error: <tmp>/run.partial/metrics.json: No space left on device; the fit resumes after epoch 1 with `exotask fit --resume <tmp>/run` (<tmp>/run.partial keeps it)'),
    'ctrl-c-transfer': (130, 'error: interrupted; nothing was written'),
    'ctrl-c-export': (130, 'error: interrupted; nothing was written'),
}


# -- running the cases ---------------------------------------------------------------------------------------

def make_inputs(root: Path, ckpt: Path | None = None) -> tuple[Path, Path]:
    """A small fitted checkpoint (``ckpt``, else one fitted here) and a folder of valid synthetic recordings to
    derive bad inputs from."""
    from exotask.recordings.csvformat import write_folder
    from exotask.recordings.synth import SynthSettings, generate

    write_folder(generate(SynthSettings(**SYNTH)), root / "recordings")
    if ckpt is None:
        from exotask.config import parse_config
        from exotask.workflows.fit import fit

        cfg = parse_config({"seed": 0, "data": {"synth": SYNTH}, "pipeline": {"stride": 8},
                            "train": {"epochs": 1, "batch_size": 64}})
        fit(cfg, ["gait_phase"], root / "gpr")
        ckpt = root / "gpr" / "model.ckpt"
    return ckpt, root / "recordings"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, gpr):
    return make_inputs(tmp_path_factory.mktemp("inputs"), gpr)


def files_under(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def run_case(case: Case, folder: Path, inputs, monkeypatch) -> tuple[int, str, set[str], set[str]]:
    """Build the case's inputs in ``folder``, run its command in this process; the exit code, stderr with the
    folder written ``<tmp>``, and the files before and after."""
    for name in case.plugins:
        monkeypatch.syspath_prepend(str(PLUGINS / name))
    for mod in [m for m in sys.modules if m.startswith(FIXTURE_MODULES)]:
        monkeypatch.delitem(sys.modules, mod)
    args = case.build(Setup(folder, *inputs))
    before = files_under(folder)
    if case.interrupt is not None:
        case.interrupt(monkeypatch)
    done = run(*args, cwd=folder)  # the console entry point itself, as `exotask ...` runs it
    err = done.stderr.strip().replace(str(folder), "<tmp>").replace(str(ROOT), "<repo>")
    return done.returncode, err, before, files_under(folder)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case, tmp_path, inputs, monkeypatch):
    code, err, before, after = run_case(case, tmp_path, inputs, monkeypatch)
    assert "\n" not in err and "Traceback" not in err, err
    assert (code, err) == EXPECTED[case.id], err
    kept = {p for p in after - before if p.split("/")[0] in case.kept}
    assert after - kept == before, sorted(after ^ before)  # nothing half-written, nothing left behind
    assert {p.split("/")[0] for p in kept} == set(case.kept)


def test_ctrl_c_during_a_fit_from_the_terminal(tmp_path):
    """A real SIGINT, as a terminal sends it, in the first epoch (nothing to resume yet) of a fit."""
    env = {**os.environ, "PYTHONPATH": "", "OMP_NUM_THREADS": "1"}
    cfg = tmp_path / "slow.yaml"
    cfg.write_text(yaml.safe_dump({"data": {"synth": SYNTH}, "pipeline": {"stride": 1},
                                   "train": {"epochs": 1, "batch_size": 8}}))
    proc = subprocess.Popen([sys.executable, "-m", "exotask.cli", "fit", "--tasks", "gait_phase", "--config", str(cfg),
                             "--out", str(tmp_path / "run")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=tmp_path)
    deadline = time.time() + 120
    while not any(tmp_path.glob("run.partial/resume.json")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # inside the first epoch
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip() == "error: interrupted; nothing was written", err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slow.yaml"]


CTRL_C_FIT_ROW = ("ctrl-c-fit", "interruption", "Ctrl-C (SIGINT) during the first epoch of `exotask fit`",
                  "error: interrupted; nothing was written", 130, "test_ctrl_c_during_a_fit_from_the_terminal")
RESUME_ROW = ("ctrl-c-fit-later", "interruption", "Ctrl-C after an epoch of `exotask fit` has finished",
              "error: interrupted; the fit resumes after epoch 2 with `exotask fit --resume <out>` (<out>.partial keeps it)",
              130, "tests/unit/workflows/test_fit.py::test_ctrl_c_keeps_a_resumable_fit_and_the_same_command_resumes_it")


def table(rows) -> str:
    lines = ["| # | area | input | the one-line error (stderr) | exit | test |", "|---|---|---|---|---|---|"]
    for i, (_cid, area, what, error, code, test) in enumerate(rows, 1):
        cell = f"`{error}`".replace("|", "\\|") if error else "(none: stderr stays empty)"
        lines.append(f"| {i} | {area} | {what} | {cell} | {code} | `{test}` |")
    return "\n".join(lines) + "\n"


def documented_rows():
    rows = [(c.id, c.area, c.what + (f" (kept: `{', '.join(c.kept)}`, resumable)" if c.kept else ""),
             EXPECTED[c.id][1], EXPECTED[c.id][0], f"test_bad_input[{c.id}]") for c in CASES]
    return rows + [CTRL_C_FIT_ROW, RESUME_ROW]


def test_the_documented_table_is_the_one_the_suite_checks():
    text = DOC.read_text()
    start, end = text.index("<!-- table -->") + len("<!-- table -->\n"), text.index("<!-- /table -->")
    assert text[start:end] == table(documented_rows()), "rerun: python -m tests.e2e.test_bad_inputs --write"
    assert len(documented_rows()) >= 30


if __name__ == "__main__":  # print what every case gives now (or, with --write, the table into docs/reliability.md)
    import tempfile

    if sys.argv[1:] == ["--write"]:
        text = DOC.read_text()
        start, end = text.index("<!-- table -->") + len("<!-- table -->\n"), text.index("<!-- /table -->")
        DOC.write_text(text[:start] + table(documented_rows()) + text[end:])
        sys.exit(0)

    with tempfile.TemporaryDirectory() as tmp:
        inputs_ = make_inputs(Path(tempfile.mkdtemp(dir=tmp)))
        only = sys.argv[1:]
        for case in CASES:
            if only and case.id not in only:
                continue
            print(f"# {case.id}", file=sys.stderr, flush=True)
            folder = Path(tempfile.mkdtemp(dir=tmp))
            with pytest.MonkeyPatch.context() as m:
                code, err, before, after = run_case(case, folder, inputs_, m)
            left = sorted(after ^ before)
            print(f"{case.id}\t{code}\t{err}" + (f"\tLEFT {left}" if left else ""), flush=True)
