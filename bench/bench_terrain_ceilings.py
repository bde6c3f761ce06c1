"""Terrain for a new user: the same-person ceiling beside per-user calibration, per person.

    python bench/bench_terrain_ceilings.py [--config results/hugadb-tc-calibration/config.yaml] [--pretrain-dir DIR] [--write FILE]

Model 1's structure (the fold's gait-phase backbone, pretrained without the fold's people, frozen; a terrain
head at the config's attach block, trained with the config's head settings on stored features). Each person's
recordings with terrain labels in two halves by recording, each half holding every terrain (recordings are
dealt to the half with fewer samples of the terrain they hold most of; a person with a terrain in one recording
only is skipped); the head trains on the
windows of one half (a window every ``--stride`` samples, as many of each terrain as the rarest has) and tests on
the other, then the other way round; the mean of the two. What calibration could reach with a long calibration
walk. (The other ceiling, a head trained on the other people without calibration, is the experiment's
``population`` model.)

Tests use the deployed window length (1.6 s) at every sample. Backbones come from the config's
``experiment.pretrain_dir``, or ``--pretrain-dir`` (run the calibration experiment or ``bench_terrain_calibration.py``
first).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.config import load_config  # noqa: E402
from exotask.contracts.registry import discover_tasks  # noqa: E402
from exotask.data.specs import FewShotSpec  # noqa: E402
from exotask.data.windowset import WindowSet  # noqa: E402
from exotask.experiments.data_efficiency import calibration_folds, fold_folder, scored_windows  # noqa: E402
from exotask.experiments.models import Build, build  # noqa: E402
from exotask.experiments.settings import experiment_settings  # noqa: E402
from exotask.workflows.recordings import load_recordings  # noqa: E402
from exotask.workflows.reports import class_summary  # noqa: E402
from exotask.workflows.tasks import resolve_task  # noqa: E402
from exotask.workflows.trainer import quiet_lightning  # noqa: E402
from exotask.workflows.transfer import HeadRun, HeadWindows, score_head, train_head  # noqa: E402


def split_recordings(recs, classes):
    """Two halves of a person's recordings with every terrain in each, as balanced as whole recordings allow:
    recordings go, rarest terrain first, to the half with fewer samples of that terrain. None when a terrain
    lies in a single recording (no split by recording can test and train it)."""
    counts = [np.array([(r.labels["terrain"] == c).sum() for c in classes]) for r in recs]
    totals = np.sum(counts, axis=0)
    halves: list[list] = [[], []]
    held = [np.zeros(len(classes)), np.zeros(len(classes))]
    for i in sorted(range(len(recs)), key=lambda i: -(counts[i] / np.maximum(totals, 1)).max()):
        c = int(np.argmax(counts[i] / np.maximum(totals, 1)))  # the terrain this recording holds most of, relatively
        h = 0 if held[0][c] <= held[1][c] else 1
        halves[h].append(recs[i])
        held[h] += counts[i]
    if not ((held[0] > 0) & (held[1] > 0)).all():
        return None
    return halves


def train_and_score(ckpt, cfg, resolved, halves, stride: int, epochs: int) -> dict:
    """Model 1's structure trained on every labelled window of the first half (balanced terrains), tested on the
    deployed window length at every labelled sample of the second half."""
    tasks = {"terrain": resolved.task}
    train = WindowSet(halves[0], tasks, cfg.pipeline.model_copy(update={"stride": stride}))
    test = WindowSet(halves[1], tasks, cfg.pipeline.model_copy(update={"stride": 1}))
    model = build("pretrained", Build(cfg, resolved, ckpt, cfg.backbone))  # Model 1
    labelled, _ = FewShotSpec(by="balanced").split(cfg.seed).make(train, "terrain")
    ends = np.flatnonzero(test.valid["terrain"][test.ends])
    # a head on stored features: trained (the training windows) and tested (the other half's) apart
    recipe = cfg.transfer.head.model_copy(update={"epochs": epochs, "transitions": 0})
    run = HeadRun(cfg.train.batch_size, cfg.seed, cfg.train, cache_features=True)
    train_head(model, HeadWindows(train, labelled.train), recipe, run)
    result = score_head(model, HeadWindows(test, ends[:0], test=scored_windows(test, ends, "deployed")), run)
    summary = class_summary(np.array(result.matrices["terrain/confusion"]), list(resolved.task.class_names()))
    return {"balanced_accuracy": result.test["terrain/balanced_accuracy"],
            "recall": {c[len("recall/"):]: v for c, v in summary.items() if c.startswith("recall/")},
            "train_windows": int(labelled.train.size * train.n_copies)}


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=Path("results/hugadb-tc-calibration/config.yaml"))
    ap.add_argument("--stride", type=int, default=2, help="a training window every this many samples")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--pretrain-dir", type=Path, default=None, help="the fold backbones' folder (default: the"
                    " config's experiment.pretrain_dir)")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    cfg = load_config(args.config)
    exp = experiment_settings(cfg)
    resolved = resolve_task(cfg, "terrain", discover_tasks())
    start = time.perf_counter()
    recordings, _ = load_recordings(cfg.data, cfg.source)
    with_terrain = [r for r in recordings if "terrain" in r.labels and (r.labels["terrain"] != "").any()]
    people = exp.calibration_subjects or sorted({r.subject for r in recordings})
    rows: dict[str, list[dict]] = {}
    classes = list(resolved.task.class_names())
    with quiet_lightning():
        for fold in calibration_folds(people, exp.calibration_folds):
            ckpt = (args.pretrain_dir or Path(exp.pretrain_dir or "pretrain")) / fold_folder(fold) / "model.ckpt"
            if not ckpt.is_file():
                raise SystemExit(f"{ckpt} is missing: run the calibration experiment first (it pretrains the backbones)")
            for person in fold:
                mine = sorted((r for r in with_terrain if r.subject == person), key=lambda r: r.recording_id)
                halves = split_recordings(mine, classes)
                if halves is None:
                    print(f"{person}: no split by recording gives both halves every terrain; skipped", flush=True)
                    continue
                rows[person] = [train_and_score(ckpt, cfg, resolved, (halves[i], halves[1 - i]), args.stride,
                                                args.epochs) for i in (0, 1)]
                print(f"{person}: {100 * np.mean([s['balanced_accuracy'] for s in rows[person]]):.1f}"
                      f" ({time.perf_counter() - start:.0f} s)", flush=True)
    vals = np.array([np.mean([s["balanced_accuracy"] for s in r]) for r in rows.values()])
    recall = [np.mean([np.mean([s["recall"][c] for s in r]) for r in rows.values()]) for c in classes]
    worst = list(rows)[int(np.argmin(vals))]
    lines = [f"Command: `{command()}` ({(time.perf_counter() - start) / 60:.1f} min). Head at {resolved.attach},"
             f" window_scale {resolved.window_scale}, {args.epochs} epochs, a training window every {args.stride}"
             " samples (balanced terrains); each person's recordings in two halves by recording, each half trains"
             " once and the other tests. Balanced accuracy %, mean of the two halves; mean ± std over people.", "",
             "| ceiling | " + " | ".join(rows) + " | mean ± std | worst | " + " | ".join(f"recall {c} %" for c in classes)
             + " |", "|---|" + "---|" * (len(rows) + 2 + len(classes)),
             "| all labels of the same person, split by recording | " + " | ".join(f"{100 * v:.1f}" for v in vals)
             + f" | {100 * vals.mean():.1f} ± {100 * vals.std(ddof=1):.1f} | {worst} ({100 * vals.min():.1f}) | "
             + " | ".join(f"{100 * v:.1f}" for v in recall) + " |"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
