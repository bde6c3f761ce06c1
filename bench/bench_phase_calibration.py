"""Gait phase for a new wearer: the population model's gait-phase head calibrated on K of the wearer's gait cycles.

    python bench/bench_phase_calibration.py --runs DIR [--cycles 2,5,10,20] [--seeds 0,1,2] [--variants head,...]
        [--draw cycles|terrain] [--out WORK] [--test-stride 16] [--json FILE] [--write FILE]

``--runs``: the run folders of a leave-one-subject-out gait-phase experiment (``exotask experiment gait-phase
--splits subject``), one per held-out person (``DIR/seed*/model.ckpt``, whose ``metrics.json`` names the person).
For every person with at least max(K) + 5 labelled gait cycles, and every seed: max(K) cycles are drawn at random
(seeded) from the person's recordings; the K-cycle training sets are the first K of them in a seeded order (so
K = 2 ⊂ 5 ⊂ 10 ⊂ 20); ``--draw terrain`` spreads the drawn cycles, and the first K of them, as evenly over the
terrains as they go (a calibration walk that covers each terrain). Every one is tested on the same windows: the person's labelled windows that share no
sample with any window of the max(K) cycles (so none holds a sample a calibration read), at the deployed window length, every ``--test-stride``-th sample. "none" scores the
population head as it is on those windows; each variant trains the fold model's own gait-phase head (and, for some,
its last blocks) further with the one head-training API (:func:`exotask.workflows.transfer.train_head`, what
``exotask calibrate --task gait_phase`` runs). ``selected`` is the variant chosen for each person by the mean RMSE
at 10 cycles of the *other* people (leave-one-person-out selection: no person's own test windows choose its
recipe). Finished runs are kept under ``--out`` (one JSON each), so the script resumes.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from report import circular_mean, command, emit, phase_error  # noqa: E402

from exotask.config import HeadRecipe  # noqa: E402
from exotask.contracts.reader import open_data  # noqa: E402
from exotask.data.fewshot import (  # noqa: E402
    Intervals,
    cycle_intervals,
    deal_evenly,
    draw,
    fold_intervals,
    hold_back,
    interval_values,
    split_by_intervals,
)
from exotask.data.windowset import WindowSet  # noqa: E402
from exotask.fileio import atomic_write_text  # noqa: E402
from exotask.gait.contact import ContactSettings  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.workflows.trainer import quiet_lightning, quiet_messages  # noqa: E402
from exotask.workflows.transfer import HeadModel, HeadRun, HeadWindows, parse_freeze, score_head, train_head  # noqa: E402

TASK = "gait_phase"
METRIC = f"{TASK}/rmse"
#: the recipes compared: name → (description, HeadRecipe settings); Adam, no weight decay, the learning rate
#: constant (HeadRun's default optimiser settings), on windows at every sample of the K cycles (Person's windows)
VARIANTS: dict[str, tuple[str, dict]] = {
    "head": ("the head alone, lr 1e-3 constant, 10 epochs", {"lr": 1e-3, "epochs": 10, "freeze": "all"}),
    "head_slow": ("the head alone, lr 1e-4 constant, 10 epochs", {"lr": 1e-4, "epochs": 10, "freeze": "all"}),
    "head_long": ("the head alone, lr 1e-3 constant, 30 epochs", {"lr": 1e-3, "epochs": 30, "freeze": "all"}),
    "head_held": ("the head alone, lr 1e-3 constant, up to 30 epochs: as many as one held-back cycle of the K"
                  " says, then all K train", {"lr": 1e-3, "epochs": 30, "freeze": "all"}),
    "head_slow_held": ("the head alone, lr 1e-4 constant, up to 10 epochs: as many as one held-back cycle of the K"
                       " says, 0 included (the head kept as it came when no epoch beats it there), then all K train",
                       {"lr": 1e-4, "epochs": 10, "freeze": "all"}),
    "head_slow_cv": ("the head alone, lr 1e-4 constant, up to 10 epochs: as many as a cross-validation over the K"
                     " cycles says (min(K, 5) folds, each cycle held back once; their losses weighted by windows), 0"
                     " included (the head kept as it came when no epoch beats it), then all K train",
                     {"lr": 1e-4, "epochs": 10, "freeze": "all"}),
    "last2": ("the head and blocks 8-9, lr 1e-4 constant, 10 epochs", {"lr": 1e-4, "epochs": 10, "freeze": "7"}),
    "all": ("every block and the head (BatchNorm statistics adapt to the wearer), lr 1e-4 constant, 10 epochs",
            {"lr": 1e-4, "epochs": 10, "freeze": "none"}),
    "offset": ("no training: the head's output turned by the circular mean of its error on the K cycles' windows"
               " (one parameter, the wearer's or the lab's constant lead; `exotask calibrate --method offset`)",
               {"method": "offset"}),
}
#: variants whose epoch count one held-back cycle of the K chooses
HELD_BACK = {"head_held", "head_slow_held"}
#: variants whose epoch count a cross-validation over the K cycles chooses, in at most this many folds
CROSS_VALIDATED = {"head_slow_cv": 5}
SELECT_AT = 10


def fold_runs(runs: Path) -> list[tuple[str, Path]]:
    """(held-out person, checkpoint) of each run folder under ``runs``, in the people's order."""
    out = []
    for d in sorted(runs.glob("seed*")):
        metrics = d / "metrics.json"
        if not metrics.is_file():
            continue
        people = json.loads(metrics.read_text()).get("test_subjects", [])
        if len(people) != 1:
            raise SystemExit(f"{d}: tests {people}; a leave-one-subject-out run tests one person")
        out.append((people[0], d / "model.ckpt"))
    if not out:
        raise SystemExit(f"no finished run folders (seed*/metrics.json) under {runs}")
    return sorted(out)


class Person:
    """Held-out people's windows at every sample (one person, or a whole folder of another lab's), their labelled
    gait cycles and the fold's model. ``events``: contact settings over the model's own (another definition of the
    gait events, e.g. ``{"foot_strike_shift_s": 0.08}``): the labels the new data has."""

    def __init__(self, person: str | list[str], ckpt: Path, data: Path | None, events: dict | None = None):
        people = [person] if isinstance(person, str) else list(person)
        self.person, self.ckpt = "+".join(people), ckpt
        self.loaded = load_model(ckpt)
        desc = self.loaded.meta["data"]
        recs, _ = open_data(data or desc["path"], desc["format"], desc["options"])
        recs = [r for r in recs if r.subject in people]
        task = self.loaded.module.tasks[TASK]
        options = task.options.model_dump()
        options["contact"] = {**options["contact"], **(events or {})}
        task = type(task)(options)  # the new data's labels; the model's head is the one trained
        self.windows = WindowSet(recs, {TASK: task}, self.loaded.pipeline.model_copy(update={"stride": 1}))
        self.contact = ContactSettings.model_validate(options["contact"])
        self.cycles = cycle_intervals(self.windows, TASK, self.contact)
        self.batch = int(self.loaded.meta["config"]["train"]["batch_size"])

    def terrain_draw(self, n: int, seed: int) -> tuple[Intervals, np.ndarray]:
        """``n`` cycles spread as evenly as they go over the terrains (cycles lying wholly in one), in an order
        that deals them round the terrains (so that the first K of it are spread as evenly too; which terrains get
        one more is seeded): the pool of cycles and the order, as indices into it."""
        seq = deal_evenly(interval_values(self.windows, self.cycles, "terrain"), n, seed, "gait cycles")
        pool = self.cycles.take(seq)  # what `exotask calibrate --spread-over terrain` draws (its first K)
        return pool, np.searchsorted(pool.start, self.cycles.start[seq])

    def draws(self, seed: int, cycles: list[int], test_stride: int, pool_size: int | None = None,
              by_terrain: bool = False) -> tuple[dict, np.ndarray, np.ndarray]:
        """For ``seed``: per K, the training window ends and (K > 1) those ends split into (training, held-back:
        one cycle), and the held-back ends of each of min(K, 5) folds of the K cycles (a cross-validation); the
        test windows (deployed length, one end in ``test_stride``) and their terrain. ``by_terrain``: the cycles
        spread evenly over the terrains (:meth:`terrain_draw`) instead of drawn at random from all of them."""
        ws, kmax = self.windows, pool_size or max(cycles)
        if by_terrain:
            pool, order = self.terrain_draw(kmax, seed)
        else:
            pool = draw(self.cycles, kmax, None, seed, "gait cycles")
            order = np.random.default_rng([seed, 7]).permutation(kmax)
        train = {}
        for k in cycles:
            chosen = pool.take(order[:k])
            split = split_by_intervals(ws, TASK, chosen, keep_overlap=False)[0]
            held, folds = None, []
            if k > 1:
                rest, back = hold_back(chosen, 1, seed)
                held = split_by_intervals(ws, TASK, rest, keep_overlap=False, held=back)[0]
                folds = [split_by_intervals(ws, TASK, chosen, keep_overlap=False, held=part)[0].val
                         for part in fold_intervals(chosen, min(k, max(CROSS_VALIDATED.values())), seed)]
            train[k] = (split.train, held, folds)
        # no test window shares a sample with a window of any drawn cycle: each cycle reaches back one window
        span = int(ws.spans.max())
        reach = Intervals(np.maximum(pool.start - span + 1, 0), pool.end, pool.cls)
        test_ends = split_by_intervals(ws, TASK, reach, keep_overlap=False)[0].test[::test_stride]
        copy_ = ws.pipeline.window_seconds.index(ws.pipeline.deployed_seconds())
        test = test_ends * ws.n_copies + copy_
        return train, test, ws.label_at_ends("terrain", test_ends)


def signed_errors(module, windows: WindowSet, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per labelled window of ``idx``: the circular signed error (prediction − label, % of the cycle, in
    [-50, 50)) and the label (%); and which of ``idx`` were labelled."""
    module.eval()
    errs, labels, labelled = [], [], []
    with torch.no_grad():
        for i in range(0, idx.size, 512):
            b = windows.batch(idx[i : i + 512])
            out = module(b["x"], [TASK], b["scale"])[TASK]
            ok = b["valid"][TASK]
            pred = torch.atan2(out[ok, 1], out[ok, 0])
            true = torch.atan2(b["target"][TASK][ok, 1], b["target"][TASK][ok, 0])
            errs.append((torch.remainder(pred - true + math.pi, 2 * math.pi) - math.pi).numpy() * 100 / (2 * math.pi))
            labels.append(torch.remainder(true, 2 * math.pi).numpy() * 100 / (2 * math.pi))
            labelled.append(ok.numpy())
    return np.concatenate(errs), np.concatenate(labels), np.concatenate(labelled)


def offsets(module, windows: WindowSet, idx: np.ndarray, terrain: np.ndarray) -> dict:
    """The mean signed error (lead) overall and per terrain, and three oracles computed on the test windows
    themselves: the RMSE left if the person's constant offset were removed, if each terrain's were, and if the mean error of every
    tenth of the cycle (by label) of each terrain were removed (a person's own systematic error, which no
    calibration of the head can beat; what is left is the error that varies from step to step)."""
    e, phase, ok = signed_errors(module, windows, idx)
    t = terrain[ok]
    left, warp = e.copy(), e.copy()
    bins = np.minimum((phase // 10).astype(int), 9)
    by = {}
    for name in sorted(set(t) - {""}):
        sel = t == name
        by[name] = float(circular_mean(e[sel]))
        left[sel] = phase_error(e[sel], by[name])
        for b in range(10):
            cell = sel & (bins == b)
            if cell.any():
                warp[cell] = phase_error(e[cell], circular_mean(e[cell]))
    lead = float(circular_mean(e))
    return {"lead": lead, "lead_by_terrain": by, "rmse_without_lead": float(np.sqrt((phase_error(e, lead) ** 2).mean())),
            "rmse_without_offsets": float(np.sqrt((left ** 2).mean())),
            "rmse_without_systematic": float(np.sqrt((warp ** 2).mean()))}


def one_run(p: Person, seed: int, variant: str | None, train, test: np.ndarray, terrain: np.ndarray,
            keep: list | None = None) -> dict:
    """The fold model's head scored as it is (``variant`` None) or trained further as ``variant`` says, on
    ``train`` (the K cycles' window ends, and their split with one cycle held back); ``keep`` receives the module."""
    module = copy.deepcopy(p.loaded.module)
    run = HeadRun(p.batch, seed, cache_features=True)
    none = np.zeros(0, dtype=np.int64)
    if variant in HELD_BACK and train[1] is not None:
        data = HeadWindows(p.windows, train[1].train, train[1].val, test=test, groups={"terrain": terrain})
    elif variant in CROSS_VALIDATED and train[2]:
        data = HeadWindows(p.windows, train[0], test=test, groups={"terrain": terrain}, folds=train[2])
    else:
        data = HeadWindows(p.windows, train[0] if train is not None else none, test=test, groups={"terrain": terrain})
    start = time.perf_counter()
    with quiet_lightning(), quiet_messages("exotask.workflows"):
        if variant is None:
            result = score_head(HeadModel.own(module, TASK, list(module.backbone.names), True), data, run)
        else:
            recipe = HeadRecipe.model_validate(VARIANTS[variant][1])
            frozen = parse_freeze(recipe.freeze, module.backbone)
            result = train_head(HeadModel.own(module, TASK, frozen, recipe.bn_fixed), data, recipe, run)
    if keep is not None:
        keep.append(module)
    extra = offsets(module, p.windows, test, terrain) if variant is None else {}
    return {"rmse": result.test[METRIC], "by_terrain": {t: row[METRIC] for t, row in result.by_group["terrain"].items()},
            "train_windows": result.train_windows, "test_windows": int(test.size), "epochs": result.epochs,
            "seconds": round(time.perf_counter() - start, 1), **extra}


def same_settings(out: Path, settings: dict) -> None:
    """Finished runs under ``out`` were made with ``settings`` (recorded at the first run there): another setting
    would silently reuse them, so it ends the script with one line."""
    path = out / "settings.json"
    if path.is_file():
        stored = json.loads(path.read_text())
        if stored != settings:
            raise SystemExit(f"{out} holds runs made with {stored}, not {settings}: give another --out")
        return
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(settings) + "\n")


def sweep(args, folds: list[tuple[str, Path]]) -> tuple[list[dict], list[str]]:
    """Every (person, seed, variant, K) run, from ``args.out`` where it is stored; the people skipped (too few
    cycles) with their cycle counts."""
    same_settings(args.out, {"pool": args.pool, "test_stride": args.test_stride,
                             **({"draw": args.draw} if args.draw != "cycles" else {})})
    rows, skipped = [], []
    need = args.pool + 5
    for person, ckpt in folds:
        where = args.out / f"subject{person}"
        todo = [(seed, variant, k) for seed in args.seeds for variant in [None, *args.variants]
                for k in ([0] if variant is None else args.cycles)]
        paths = {key: where / f"seed{key[0]}" / f"{key[1] or 'none'}-{key[2]}.json" for key in todo}
        if all(path.is_file() for path in paths.values()):
            rows += [json.loads(path.read_text()) for path in paths.values()]
            continue
        p = Person(person, ckpt, args.data)
        if len(p.cycles) < need:
            skipped.append(f"{person} ({len(p.cycles)} cycles)")
            continue
        draws = {}
        for (seed, variant, k), path in paths.items():
            if path.is_file():
                rows.append(json.loads(path.read_text()))
                continue
            if seed not in draws:
                draws[seed] = p.draws(seed, args.cycles, args.test_stride, args.pool, args.draw == "terrain")
            train, test, terrain = draws[seed]
            row = {"person": person, "seed": seed, "variant": variant or "none", "cycles": k,
                   **one_run(p, seed, variant, train.get(k), test, terrain)}
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, json.dumps(row, indent=1) + "\n")
            rows.append(row)
            print(f"[{person} seed {seed}] {row['variant']} K={k}: {row['rmse']:.3f} % ({row['seconds']} s)", flush=True)
    return rows, skipped


def table(rows: list[dict], cycles: list[int], variants: list[str]) -> dict:
    """Per variant and K: each person's mean over seeds, and per terrain; plus the leave-one-person-out choice."""
    people = sorted({r["person"] for r in rows})

    def mean(sel, key="rmse", terrain=None):
        vals = [r["by_terrain"].get(terrain) if terrain else r[key] for r in sel]
        vals = [v for v in vals if v is not None]
        return float(np.mean(vals)) if vals else None

    out: dict = {"people": people, "before": {}, "variants": {}}
    for p in people:
        sel = [r for r in rows if r["person"] == p and r["variant"] == "none"]
        out["before"][p] = {"rmse": mean(sel), "by_terrain": {t: mean(sel, terrain=t) for t in
                                                             sorted({t for r in sel for t in r["by_terrain"]})},
                            "lead": mean(sel, "lead"), "rmse_without_offsets": mean(sel, "rmse_without_offsets"),
                            **({"rmse_without_lead": mean(sel, "rmse_without_lead")}
                               if all("rmse_without_lead" in r for r in sel) else {}),
                            "rmse_without_systematic": mean(sel, "rmse_without_systematic")}
    for v in variants:
        out["variants"][v] = {}
        for k in cycles:
            per = {}
            for p in people:
                sel = [r for r in rows if r["person"] == p and r["variant"] == v and r["cycles"] == k]
                if sel:
                    per[p] = {"rmse": mean(sel), "by_terrain": {t: mean(sel, terrain=t) for t in
                                                               sorted({t for r in sel for t in r["by_terrain"]})}}
            out["variants"][v][str(k)] = per
    # leave-one-person-out choice of the recipe: the variant with the lowest mean at SELECT_AT cycles over the others
    at = str(SELECT_AT if SELECT_AT in cycles else cycles[-1])
    chosen = {}
    for p in people:
        scores = {v: np.mean([out["variants"][v][at][q]["rmse"] for q in people if q != p
                              and q in out["variants"][v][at]]) for v in variants}
        chosen[p] = min(scores, key=scores.get)
    out["chosen"] = chosen
    out["variants"]["selected"] = {str(k): {p: out["variants"][chosen[p]][str(k)][p] for p in people
                                            if p in out["variants"][chosen[p]][str(k)]} for k in cycles}
    return out


def markdown(t: dict, args, skipped: list[str], minutes: float, rows: list[dict]) -> list[str]:
    people, cycles = t["people"], args.cycles
    before = t["before"]
    own = sum(r["seconds"] for r in rows) / 60  # runs resumed from --out count with the time they took then
    lines = ["# Gait phase for a new wearer: the population head calibrated on K of the wearer's cycles", "",
             f"`{command()}` ({minutes:.1f} min; the {len(rows)} runs took {own:.1f} min themselves, resumed ones"
             " included). Leave one subject out: each person's fold model (trained on the",
             "other people), then its gait-phase head trained further on K of the person's gait cycles"
             + (" spread evenly over the three terrains" if args.draw == "terrain" else "") + " (seeds "
             f"{', '.join(map(str, args.seeds))}: which cycles, the order of batches); tested on the person's windows",
             f"that share no sample with a window of the {args.pool} drawn cycles (1.6-s windows, one end in"
             f" {args.test_stride}). RMSE in",
             "% of the gait cycle (circular); per person the mean over seeds, then mean ± std and the worst over people.",
             f"People: {', '.join(people)}" + (f"; skipped (fewer than {args.pool + 5} cycles): {', '.join(skipped)}"
                                               if skipped else "") + ".", "",
             "Variants: " + "; ".join(f"`{v}`: {VARIANTS[v][0]}" for v in args.variants)
             + f"; `selected`: per person, the variant whose mean at {SELECT_AT} cycles over the *other* people is"
             " lowest (" + ", ".join(f"{p} {v}" for p, v in t["chosen"].items()) + ").", "",
             "| recipe | K | mean ± std | worst person | vs before (mean) | people worse than before by > 0.1 |",
             "|---|---|---|---|---|---|"]
    b = np.array([before[p]["rmse"] for p in people])
    lines.append(f"| before calibration | 0 | {b.mean():.2f} ± {b.std():.2f} | {b.max():.2f} ({people[int(b.argmax())]}) |"
                 " - | - |")
    if all("rmse_without_lead" in before[p] for p in people):
        c = np.array([before[p]["rmse_without_lead"] for p in people])
        lines.append(f"| before, the person's constant offset removed (an oracle on the test windows) | 0 |"
                     f" {c.mean():.2f} ± {c.std():.2f} | {c.max():.2f} ({people[int(c.argmax())]}) |"
                     f" {100 * (c.mean() / b.mean() - 1):+.0f} % | - |")
    o = np.array([before[p]["rmse_without_offsets"] for p in people])
    lines.append(f"| before, each terrain's constant offset removed (an oracle on the test windows) | 0 |"
                 f" {o.mean():.2f} ± {o.std():.2f} | {o.max():.2f} ({people[int(o.argmax())]}) |"
                 f" {100 * (o.mean() / b.mean() - 1):+.0f} % | - |")
    w = np.array([before[p]["rmse_without_systematic"] for p in people])
    lines.append(f"| before, the mean error of every tenth of the cycle of each terrain removed (an oracle) | 0 |"
                 f" {w.mean():.2f} ± {w.std():.2f} | {w.max():.2f} ({people[int(w.argmax())]}) |"
                 f" {100 * (w.mean() / b.mean() - 1):+.0f} % | - |")
    for v in [*args.variants, "selected"]:
        for k in cycles:
            per = t["variants"][v][str(k)]
            if len(per) != len(people):
                continue
            a = np.array([per[p]["rmse"] for p in people])
            worse = [f"{p} (+{per[p]['rmse'] - before[p]['rmse']:.2f})" for p in people
                     if per[p]["rmse"] - before[p]["rmse"] > 0.1]
            lines.append(f"| {v} | {k} | {a.mean():.2f} ± {a.std():.2f} | {a.max():.2f} ({people[int(a.argmax())]}) |"
                         f" {100 * (a.mean() / b.mean() - 1):+.0f} % | {', '.join(worse) or 'none'} |")
    lines += ["", f"Per person (RMSE %, mean over seeds): before, and `selected` after K cycles; per terrain at"
              f" {SELECT_AT} cycles.", "",
              "| person | before | " + " | ".join(f"K={k}" for k in cycles) + " | terrain: before → after |",
              "|---|---|" + "---|" * len(cycles) + "---|"]
    sel = t["variants"]["selected"]
    at = str(SELECT_AT if SELECT_AT in cycles else cycles[-1])
    for p in people:
        cells = [f"{sel[str(k)][p]['rmse']:.2f}" if p in sel[str(k)] else "-" for k in cycles]
        terr = "; ".join(f"{name} {before[p]['by_terrain'][name]:.2f} → {sel[at][p]['by_terrain'].get(name, float('nan')):.2f}"
                         for name in before[p]["by_terrain"] if p in sel[at])
        lines.append(f"| {p} | {before[p]['rmse']:.2f} | " + " | ".join(cells) + f" | {terr} |")
    lines += ["", "The population model's lead (mean signed error, prediction − label, % of the cycle) per person:"
              " " + "; ".join(f"{p} {before[p]['lead']:+.2f}" for p in people) + "."]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="leave-one-subject-out run folders (seed*/model.ckpt)")
    ap.add_argument("--data", type=Path, default=None, help="the data folder (default: the one each model names)")
    ap.add_argument("--cycles", default="2,5,10,20")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--pool", type=int, default=None, help="cycles drawn per seed, of which the first K train and"
                    " none tests (default: the largest K); the same pool gives the same draws and test windows")
    ap.add_argument("--draw", choices=["cycles", "terrain"], default="cycles", help="cycles: the pool drawn at"
                    " random from all the person's cycles; terrain: spread evenly over the three terrains (a"
                    " calibration walk that covers each)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"of {', '.join(VARIANTS)}")
    ap.add_argument("--test-stride", type=int, default=16, help="test one window end in this many samples")
    ap.add_argument("--out", type=Path, default=Path("results/phase-calibration/work/runs"), help="finished runs")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    args.cycles = sorted(int(k) for k in args.cycles.split(","))
    args.pool = args.pool or max(args.cycles)
    if args.pool < max(args.cycles):
        raise SystemExit(f"--pool {args.pool} is below the largest K ({max(args.cycles)})")
    args.seeds = [int(s) for s in args.seeds.split(",")]
    args.variants = [v for v in args.variants.split(",") if v]
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant {unknown[0]}; known: {', '.join(VARIANTS)}")
    if args.data is not None and not args.data.is_dir():
        raise SystemExit(f"data folder {args.data} not found")
    start = time.perf_counter()
    rows, skipped = sweep(args, fold_runs(args.runs))
    t = table(rows, args.cycles, args.variants)
    if args.json:
        atomic_write_text(args.json, json.dumps({"command": command(), "skipped": skipped, **t, "runs": rows},
                                                indent=1) + "\n")
    emit(markdown(t, args, skipped, (time.perf_counter() - start) / 60, rows), args.write)


if __name__ == "__main__":
    main()
