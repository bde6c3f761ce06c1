"""A new wearer's terrain calibration is the same whether their recordings come as HuGaDB files or as a team's own
CSV folder (thigh + foot IMU columns, terrain labels, no contact column).

    python bench/bench_csv_calibration.py [--hugadb ../shared/data/hugadb] [--subject 09] [--epochs 3]
        [--out results/csv-calibration]

1. ``exotask fit`` a gait-phase model on every shared HuGaDB person but ``--subject`` (configs/hugadb_gpr.yaml,
   ``--epochs`` epochs: the bench compares two readings of one person, not the model's accuracy);
2. ``exotask transfer --balanced`` a population terrain head onto it from the same people
   (configs/hugadb_gpr_tc.yaml);
3. ``exotask calibrate`` that head for the person twice, at the same seed: on their HuGaDB files, and on the
   same recordings converted to the generic CSV format (bench/hugadb_csv.py, into the output folder's
   ``work/``, never committed);
4. writes ``README.md`` in ``--out``: the commands, both runs' test metrics and their difference.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
from hugadb_csv import convert  # noqa: E402


def exotask(*args: str) -> None:
    cmd = [sys.executable, "-m", "exotask.cli", *map(str, args)]
    print("$ exotask " + " ".join(map(str, args)), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hugadb", type=Path, default=ROOT.parent / "shared" / "data" / "hugadb")
    ap.add_argument("--subject", default="09")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "csv-calibration")
    a = ap.parse_args()
    if not a.hugadb.is_dir():
        raise SystemExit(f"HuGaDB files not found at {a.hugadb} (give --hugadb)")
    work = a.out / "work"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    start = time.perf_counter()
    without = f"data.exclude_subjects=[\"{a.subject}\"]"
    exotask("fit", "--tasks", "gait_phase", "--config", "configs/hugadb_gpr.yaml", "--data", a.hugadb, "--set", without,
            "--epochs", a.epochs, "--out", work / "gpr")
    exotask("transfer", "--from", work / "gpr" / "model.ckpt", "--task", "terrain", "--config",
            "configs/hugadb_gpr_tc.yaml", "--data", a.hugadb, "--set", without, "--balanced", "--epochs", a.epochs,
            "--out", work / "population")
    options = yaml.safe_load((ROOT / "configs" / "hugadb_gpr_tc.yaml").read_text())["data"]["options"]
    csv = convert(a.hugadb, a.subject, work / f"csv-{a.subject}", options)
    ckpt = work / "population" / "model.ckpt"
    runs = {"HuGaDB files": ["--data", a.hugadb, "--set", f"data.subjects=[\"{a.subject}\"]"],
            "generic CSV": ["--data", csv]}
    metrics = {}
    for i, (name, data) in enumerate(runs.items()):
        out = work / f"calibrated-{i}"
        exotask("calibrate", "--from", ckpt, *data, "--seed", "0", "--out", out)
        metrics[name] = json.loads((out / "metrics.json").read_text())
    seconds = time.perf_counter() - start
    keys = ["terrain/balanced_accuracy", "terrain/accuracy", "terrain/macro_f1"]
    rows = [f"| {name} | " + " | ".join(f"{m['test'][k]:.4f}" for k in keys) + f" | {m['windows']['train']} |"
            f" {m['windows']['test']} |" for name, m in metrics.items()]
    a_, b_ = (metrics[n]["test"]["terrain/balanced_accuracy"] for n in runs)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "README.md").write_text(f"""# A new wearer from HuGaDB files or from a team's own CSV folder

**Question.** Does `exotask calibrate` give a new wearer the same terrain model whether their recordings are read
by the HuGaDB reader or come as exotask's generic CSV (thigh and foot IMU columns, terrain labels, no contact
column), at the same seed?

**Command.** `python bench/bench_csv_calibration.py --subject {a.subject} --epochs {a.epochs}` ({seconds / 60:.1f} min
on this machine, 2 CPU cores); it runs:

```
exotask fit --tasks gait_phase --config configs/hugadb_gpr.yaml --data HUGADB --set '{without}' --epochs {a.epochs} --out work/gpr
exotask transfer --from work/gpr/model.ckpt --task terrain --config configs/hugadb_gpr_tc.yaml --data HUGADB --set '{without}' --balanced --epochs {a.epochs} --out work/population
exotask calibrate --from work/population/model.ckpt --data HUGADB --set 'data.subjects=["{a.subject}"]' --seed 0 --out work/calibrated-0
exotask calibrate --from work/population/model.ckpt --data work/csv-{a.subject} --seed 0 --out work/calibrated-1
```

Split: the model never saw person {a.subject}; calibration on 5 gait cycles per terrain of that person (the head's
stored recipe), the rest of their labelled windows test. Seed 0. Date {time.strftime('%Y-%m-%d')}.

| read as | balanced accuracy | accuracy | macro F1 | training windows | test windows |
|---|---|---|---|---|---|
{chr(10).join(rows)}

**Conclusion.** Balanced accuracy {a_:.4f} from the HuGaDB files and {b_:.4f} from the CSV folder (difference
{abs(a_ - b_):.4f}): {"the same model" if abs(a_ - b_) < 5e-4 else "not the same: see the runs in work/"}. The windows and labels of the two readings are
compared sample by sample in `tests/unit/plugins/test_hugadb_as_csv.py`.
""")
    print(f"Wrote {a.out / 'README.md'}")


if __name__ == "__main__":
    main()
