"""``exotask experiment``: the paper's experiments (their settings are a config's ``experiment:`` section)."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import FORMAT_OPTION, READER_OPTION, SET_OPTION, app, experiment_app, fail, progress, say, user_errors
from .overrides import DATA_EFFICIENCY, GAIT_PHASE, Overrides, raw_settings, whole_numbers

app.add_typer(experiment_app, name="experiment")

#: the message of an interrupted experiment
KEPT = "interrupted; finished runs are kept in {out}, rerun the same command to resume"


@experiment_app.command("data-efficiency")
@user_errors(KEPT)
def data_efficiency_cmd(
    config: Path = typer.Option(Path("configs/paper_tc.yaml"), "--config", help="experiment config"),
    data: str | None = typer.Option(None, "--data", help="recordings with terrain labels and foot contact;"
                                       " default: the config's (the built-in synthetic set)"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    settings: list[str] | None = SET_OPTION,
    from_ckpt: Path | None = typer.Option(None, "--from", help="reuse this gait-phase checkpoint for Model 1"
                                             " instead of pretraining one per seed"),
    out: Path = typer.Option(Path("results/data-efficiency"), "--out", help="results folder (rerun to resume)"),
    cycles: str | None = typer.Option(None, "--cycles", help="training cycles per terrain, e.g. 1,2,5,10,20"
                                         " (--cycles and --models narrow the config's experiment.models_at to the"
                                         " K and models given)"),
    seeds: str | None = typer.Option(None, "--seeds", help="seeds, e.g. 0,1,2,3,4"),
    models: str | None = typer.Option(None, "--models", help="models to run: pretrained (Model 1), scratch"
                                         " (Model 2), mlp (Model 3); per-user calibration also population,"
                                         " population_calibrated (a head trained on the other people), joint_head,"
                                         " joint_head_calibrated (the backbone's own head, with experiment."
                                         "pretrain_task naming the task); the diagnostics finetuned, pretrained_bn"),
    epochs: int | None = typer.Option(None, "--epochs", min=1, help="override transfer.head.epochs (each model's"
                                         " training)"),
    subjects: str | None = typer.Option(None, "--subjects", help="per-user calibration (experiment.protocol"
                                           " per_subject): the people to calibrate, e.g. 06,07"),
) -> None:
    """Models 1/2/3 (frozen pretrained blocks up to the task's attach block + a new head, the same from scratch,
    a raw-input MLP) on K gait cycles per terrain, over seeds: results.json, results.md, curves, confusion matrix,
    data-efficiency curve. experiment.protocol per_subject: per-user calibration of each person."""
    from ..config import parse_config
    from ..experiments.data_efficiency import data_efficiency
    from ..experiments.settings import narrow_models_at

    flags = dict(data=data, data_format=data_format, cycles=cycles, seeds=seeds, models=models, epochs=epochs,
                 subjects=subjects)
    raw, source = raw_settings(config, Overrides(DATA_EFFICIENCY, flags, settings, option))
    if models is not None or cycles is not None:  # the sweep named here: the config's limits follow it
        raw["experiment"] = narrow_models_at(raw["experiment"])
    data_efficiency(parse_config(raw, source), out, from_ckpt, progress=progress())
    say((out / "results.md").read_text())
    say(f"Results: {out}/results.json, results.md and PNG figures")


@experiment_app.command("gait-phase")
@user_errors(KEPT)
def gait_phase_cmd(
    config: Path = typer.Option(Path("configs/hugadb_gpr_experiment.yaml"), "--config", help="fit config of each run"),
    data: str | None = typer.Option(None, "--data", help="recordings; default: the config's"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    settings: list[str] | None = SET_OPTION,
    splits: str = typer.Option("random,recording,subject", "--splits", help="split kinds to run"),
    seeds: str = typer.Option("0,1,2,3,4", "--seeds", help="one run per seed and split"),
    folds: int = typer.Option(5, "--folds", min=2, help="recording/subject splits: leave-groups-out folds (run i tests"
                              " fold i mod N); as many folds as people: leave one subject out"),
    fold: int | None = typer.Option(None, "--fold", min=0, help="recording/subject splits: every seed tests this"
                                       " fold (the spread over seeds of one fold)"),
    out: Path = typer.Option(Path("results/gait-phase"), "--out", help="results folder (rerun to resume)"),
) -> None:
    """Gait-phase RMSE, mean ± std over runs, per split (random 9:1 over windows, by recording, by subject) and
    per terrain, and per run (its test people): results.json and results.md."""
    from ..config import parse_config
    from ..experiments.gait_phase import gait_phase

    raw, source = raw_settings(config, Overrides(GAIT_PHASE, dict(data=data, data_format=data_format), settings,
                                                 option))
    kinds = [k.strip() for k in splits.split(",") if k.strip()]
    bad = [k for k in kinds if k not in ("random", "recording", "subject")]
    if bad:
        fail(f"--splits: unknown split '{bad[0]}'; allowed: random, recording, subject")
    if fold is not None and fold >= folds:
        fail(f"--fold {fold}: the folds are numbered 0 to {folds - 1} (--folds {folds})")
    gait_phase(parse_config(raw, source), out, kinds, whole_numbers("--seeds")(seeds), folds, fold=fold)
    say((out / "results.md").read_text())
