"""Frozen-backbone transfer: add a new task's head to a trained model and train only what is not frozen.

The result is one checkpoint serving every task it now has. Frozen blocks keep their weights and (by default)
their BatchNorm statistics, and the old heads are frozen too, so the old tasks' outputs stay bit-identical as
long as every block they depend on is frozen (the run warns otherwise).
"""

from __future__ import annotations

import copy
import json
import shutil
import time
from pathlib import Path

import lightning as L
from lightning.pytorch.callbacks import Callback
from torch import nn

from .backbone import Backbone
from .checkpoint import instantiate_task, load_model, task_record
from .config import DataSettings, ExotaskConfig, dump_config
from .data import WindowSet, batch_loader
from .errors import CheckpointError, ConfigError
from .fewshot import describe_protocol, fewshot_record, fewshot_split
from .module import MultiTaskModule
from .registry import discover
from .runs import (RunResult, Say, _atomic_run_dir, _finish_run_dir, _json_metrics, _plots, _report_labels,
                   describe_data, load_recordings, make_trainer, quiet_lightning, recordings_from_desc)


def parse_freeze(spec: str, backbone: Backbone) -> list[str]:
    """Blocks named by a freeze spec: ``all``, ``none``, ``N`` (blocks 1..N) or ``block1,block2``."""
    spec = spec.strip()
    if spec == "all":
        return list(backbone.names)
    if spec == "none":
        return []
    if spec.isdigit():
        n = int(spec)
        if not 0 <= n <= len(backbone.names):
            raise ConfigError(f"--freeze {spec}: the backbone has {len(backbone.names)} blocks")
        return backbone.names[:n]
    names = [s.strip() for s in spec.split(",") if s.strip()]
    bad = [n for n in names if n not in backbone.names]
    if bad:
        raise ConfigError(f"--freeze: unknown block '{bad[0]}'; use all, none, a number or names from "
                          f"{backbone.names[0]}…{backbone.names[-1]}")
    return names


class KeepFrozenInEval(Callback):
    """Keeps frozen modules in eval mode while the rest trains: BatchNorm statistics and dropout stay fixed."""

    def __init__(self, modules: list[nn.Module]):
        self.modules = modules

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        for m in self.modules:
            m.eval()


def freeze(module: MultiTaskModule, blocks: list[str], bn_fixed: bool, old_tasks: list[str]) -> list[nn.Module]:
    """Freeze the given blocks and the old tasks' heads; return the modules to keep in eval mode."""
    keep_eval: list[nn.Module] = []
    for name in blocks:
        block = module.backbone.blocks[module.backbone.names.index(name)]
        block.requires_grad_(False)
        if bn_fixed:
            keep_eval.append(block)
    for name in old_tasks:
        module.heads[name].requires_grad_(False)
        keep_eval.append(module.heads[name])
    return keep_eval


def train_and_test(module: MultiTaskModule, windows: WindowSet, train_idx, test_idx, epochs: int, batch_size: int,
                   seed: int, root: Path | None, progress: bool, say: Say, callbacks: list[Callback] = (),
                   curve_idx=None, accelerator: str = "cpu") -> dict[str, float]:
    """Train ``module`` on ``train_idx`` windows (optionally scoring ``curve_idx`` after every epoch as
    validation), then test on ``test_idx``; returns the logged test metrics."""
    L.seed_everything(seed, workers=True, verbose=False)
    trainer, _ = make_trainer(root, epochs, accelerator, progress, say, None, "last", extra_callbacks=list(callbacks))
    val = batch_loader(windows, curve_idx, batch_size, False, seed) if curve_idx is not None else None
    trainer.fit(module, train_dataloaders=batch_loader(windows, train_idx, batch_size, True, seed), val_dataloaders=val)
    return trainer.test(module, batch_loader(windows, test_idx, batch_size, False, seed), verbose=False)[0]


def transfer(ckpt: Path, task_name: str, config: ExotaskConfig | None, data_path: str | None, out: Path,
             replace: bool = False, progress: bool = False, say: Say = print, data_format: str | None = None) -> RunResult:
    """Add ``task_name`` to the model in ``ckpt`` by frozen-backbone transfer; write the run folder ``out``."""
    quiet_lightning()
    start = time.perf_counter()
    loaded = load_model(ckpt)
    module, meta = loaded.module.train(), copy.deepcopy(loaded.meta)  # frozen parts are kept in eval per batch
    user = config or ExotaskConfig()
    ts = user.transfer
    registry = discover()
    cls = registry.task_class(task_name)
    settings = user.tasks.get(task_name)
    task = instantiate_task(registry, task_name, settings.options if settings else {}, "config")
    attach = settings.attach if settings and settings.attach else cls.attach
    if task_name in module.tasks:
        if not replace:
            raise CheckpointError(f"{ckpt} already has task '{task_name}'; pass --replace to train it again")
        module.remove_task(task_name)
        meta["tasks"].pop(task_name)
    module.backbone.check_attach(attach, f"task '{task_name}'")
    if ts.train_cycles is None and ts.train_seconds is None:
        raise ConfigError("transfer needs train_cycles (--train-cycles K) or train_seconds (--train-seconds S)")

    if data_path is not None:
        opts = config.data.options if config is not None else {}
        recordings, data_desc = load_recordings(DataSettings(path=data_path, format=data_format, options=opts))
    elif config is not None and config.data.path is not None:
        recordings, data_desc = load_recordings(config.data)
    else:
        data_desc = meta["data"]
        recordings = recordings_from_desc(data_desc)
    say(f"Transfer of '{task_name}' onto {ckpt} (tasks: {', '.join(module.tasks) or 'none'}); data: {describe_data(data_desc)}")
    windows = WindowSet(recordings, {task_name: task}, loaded.pipeline)
    _report_labels(windows, say)
    contact = getattr(task.options, "contact", None) or _first_contact(module)
    record = fewshot_record(ts.train_cycles if ts.train_seconds is None else None, ts.train_seconds,
                            ts.piece_seconds, user.seed, ts.keep_overlap, contact)
    split, excluded = fewshot_split(windows, task_name, list(task.class_names() or []), record)
    say(f"Few-shot split: {describe_protocol(record)}: {split.train.size} training / {split.test.size} test window"
        f" ends (× {windows.n_copies}); {excluded} overlapping test ends "
        f"{'kept' if ts.keep_overlap else 'excluded'}")

    frozen = parse_freeze(ts.freeze, module.backbone)
    old = list(module.tasks)
    for name in old:
        changed = [b for b in module.backbone.depends_on(module.attach[name]) if b not in frozen]
        if changed:
            say(f"Warning: {', '.join(changed)} will train, so the outputs of task '{name}' will change")
    if not ts.bn_fixed and frozen and old:
        say("Warning: BatchNorm statistics of frozen blocks will adapt to the new data; old tasks' outputs will change")
    keep_eval = freeze(module, frozen, ts.bn_fixed, old)
    module.add_task(task_name, task, attach, settings.loss_weight if settings else 1.0)
    module.optim = user.train.optim()
    meta["tasks"][task_name] = task_record(task_name, task, attach, settings.loss_weight if settings else 1.0, registry)
    meta["tasks"][task_name].update({"data": data_desc, "split": record})
    meta.setdefault("history", []).append({
        "transfer": task_name, "from": str(ckpt), "frozen": frozen, "bn_fixed": ts.bn_fixed,
        "epochs": ts.epochs, "train": user.train.model_dump(mode="json"),
    })
    meta["config"]["tasks"][task_name] = (settings.model_dump(mode="json") if settings else {"attach": attach})
    module.description = meta

    tmp = _atomic_run_dir(out)
    try:
        train_idx, test_idx = windows.windows_of(split.train), windows.windows_of(split.test)
        results = train_and_test(module, windows, train_idx, test_idx, ts.epochs, user.train.batch_size, user.seed,
                                 tmp, progress, say, [KeepFrozenInEval(keep_eval)], accelerator=user.train.accelerator)
        metrics = {
            "protocol": {**record, "description": describe_protocol(record)},
            "excluded_overlapping_windows": excluded * windows.n_copies if not ts.keep_overlap else 0,
            "data": data_desc,
            "frozen": frozen,
            "windows": {"train": int(train_idx.size), "test": int(test_idx.size)},
            "test": _json_metrics(results, "test/"),
            "matrices": {k[len("test/"):]: v for k, v in module.matrices.items() if k.startswith("test/")},
        }
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        (tmp / "config.yaml").write_text(dump_config(user))
        _plots(tmp, module, windows, split, {task_name: task}, matrices=metrics["matrices"])
        _finish_run_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return RunResult(out, metrics, time.perf_counter() - start)


def _first_contact(module: MultiTaskModule):
    """Contact settings for drawing cycles: those of a task that has them (e.g. gait phase), else defaults."""
    from .events import ContactSettings

    for t in module.tasks.values():
        c = getattr(t.options, "contact", None)
        if isinstance(c, ContactSettings):
            return c
    return ContactSettings()
