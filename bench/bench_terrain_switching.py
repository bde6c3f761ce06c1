"""Terrain over time, as a controller sees it: how late a streamed terrain decision switches after a change of
terrain, how often it switches falsely in steady walking, and how it does on windows spanning a change.

    python bench/bench_terrain_switching.py --runs DIR | --joint DIR [--people 01,02,03,06,07,09] [--seeds 0]
        [--cycles 5] [--method train|offset] [--rules none,dwell0.2,...] [--out WORK] [--json FILE] [--write FILE]

``--runs``: the run folders of a leave-one-subject-out gait-phase experiment (``exotask experiment gait-phase
--splits subject``), one per held-out person. For each person, two terrain models on that fold's backbone (the
person never seen), both made with the workflows the commands run:

- ``population``: a terrain head on block 4 trained on the other people's windows, as many of each terrain as
  the rarest has (``exotask transfer --task terrain --balanced``; a window every 16th sample, as the backbone's
  training windows, 10 epochs, lr 1e-3);
- ``calibrated``: that head trained further on 5 gait cycles per terrain of the person (``--cycles``; ``exotask calibrate``;
  40 epochs, lr 1e-3 constant, a window every 2nd sample; seed = which cycles), the person's other samples test;
  ``--method offset``: each class's logit shifted on those cycles instead, nothing trained.

Each model is exported to ONNX and every recording of the person is streamed sample by sample through
:class:`exotask.stream.StreamPredictor` (one update per sample, as on the robot); the terrain probabilities of
every update are kept, and each switching rule (:class:`exotask.stream.SwitchRule`, the code the predictor runs
with ``switching=``) decides from them. Scored, per rule:

- **switch delay** at every change between two labelled terrains (HuGaDB's per-sample annotation): from the first
  foot strike of the recorded (left) leg on the new terrain (the gait events the labels use) to the first sample
  decided as the new terrain that does not switch away within 0.5 s; searched from 1 s before the change to 3 s
  after it (none: missed). Also from the annotated change itself;
- **false switches per minute** in steady walking: decision changes at samples whose whole 1.6-s window and the
  0.5 s after lie in one terrain;
- **accuracy** on samples whose window lies in one terrain and on samples whose window spans a change.

A rule may also leave the output **uncertain** (no terrain asserted, the controller keeps the last one, or a
neutral mode) while the largest probability is below a confidence; its switches and delays are then those of the
asserted terrain, and the share of steady walking left uncertain is reported.

``--joint DIR`` streams the shipped per-user recipe instead: each person's joint backbone (pretrained on gait phase
and terrain without them and one other person, ``configs/hugadb_tc_calibration.yaml``'s ``experiment.pretrain_dir``),
its own terrain head as the ``population`` model and that head calibrated on the person's cycles as ``calibrated``.

A dwell may differ by the class switched into (``levelA/stairsB``: A s into level walking, B s into either stairs,
``switching={"terrain": {"dwell_s": B, "dwell_into": {"level_walking": A}}}``). The row ``chosen on the others``
scores each person under the dwell rule chosen on the other people only (:func:`chosen_on_others`), the figure a
new person can expect from a rule chosen without them.

For the calibrated model, samples whose window overlaps a training cycle are not scored, and a change whose
search interval overlaps one is left out. Streams are cached under ``--out`` (one ``.npz`` per model), so the rules
re-score without streaming again.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_phase_calibration import fold_runs  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.config import DataSettings, parse_config  # noqa: E402
from exotask.contracts.reader import open_data  # noqa: E402
from exotask.data.fewshot import cycle_intervals, draw  # noqa: E402
from exotask.data.specs import parse_split  # noqa: E402
from exotask.data.windowset import WindowSet  # noqa: E402
from exotask.deploy.export import export_model  # noqa: E402
from exotask.fileio import atomic_write_text  # noqa: E402
from exotask.gait.contact import ContactSettings, contact_events, recording_contact, shifted  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.stream import ProbabilitySmoother, StreamPredictor, SwitchRule  # noqa: E402
from exotask.workflows.calibrate import calibration_settings  # noqa: E402
from exotask.workflows.trainer import quiet_lightning, quiet_messages  # noqa: E402
from exotask.workflows.transfer import transfer  # noqa: E402

CLASSES = ["level_walking", "stair_ascent", "stair_descent"]
#: people whose left-leg recordings hold all three terrains
PEOPLE = ["01", "02", "03", "06", "07", "09"]
STABLE_S = 0.5
#: the median delay a controller affords (ms): the bar a rule chosen on the other people must keep there
BAR_MS = 300.0
SEARCH = (-1.0, 3.0)
#: switching rules: name → (minimum dwell s, probability margin, smoothing time constant s: the predictor's
#: ProbabilitySmoother before the rule, as StreamPredictor(smoothing=, switching=) runs them; confidence: below
#: this largest probability the output is "uncertain", no terrain asserted, and the last asserted one stands)
RULES = {"none": (0.0, 0.0, 0.0, 0.0), "dwell0.1": (0.1, 0.0, 0.0, 0.0), "dwell0.2": (0.2, 0.0, 0.0, 0.0),
         "dwell0.3": (0.3, 0.0, 0.0, 0.0), "dwell0.5": (0.5, 0.0, 0.0, 0.0), "margin0.3": (0.0, 0.3, 0.0, 0.0),
         "dwell0.2+margin0.2": (0.2, 0.2, 0.0, 0.0), "smooth0.1+dwell0.2": (0.2, 0.0, 0.1, 0.0),
         "smooth0.2+dwell0.1": (0.1, 0.0, 0.2, 0.0), "smooth0.3+dwell0.1": (0.1, 0.0, 0.3, 0.0),
         "dwell0.2+uncertain0.8": (0.2, 0.0, 0.0, 0.8), "dwell0.2+uncertain0.95": (0.2, 0.0, 0.0, 0.95),
         "dwell0.1+uncertain0.95": (0.1, 0.0, 0.0, 0.95)}
#: asymmetric dwells, (into level walking, into either stairs): the model switches onto stairs early (the annotated
#: change precedes the first strike there) and back to level walking late (its window still holds the stairs), and
#: steady walking is mostly level, so a longer dwell into stairs may cut false switches at little cost in delay
RULES.update({f"level{a}/stairs{b}": ((a, b, b), 0.0, 0.0, 0.0)
              for a in (0.0, 0.1, 0.2) for b in (0.3, 0.4, 0.5, 0.7)})
UNCERTAIN = -2
#: the row of each person's dwell rule chosen on the other people (:func:`chosen_on_others`)
CHOSEN = "chosen on the others"


def population_model(fold_ckpt: Path, person: str, data: Path, out: Path) -> Path:
    """The fold backbone with a terrain head trained on every other person's windows, balanced (``exotask
    transfer --balanced``)."""
    if (out / "model.ckpt").is_file():
        return out / "model.ckpt"
    desc = load_model(fold_ckpt).meta["data"]
    cfg = parse_config({
        "seed": 0,
        "tasks": {"terrain": {"attach": "block4", "options": {"classes": CLASSES, "hidden": [100]}}},
        "data": {"path": str(data), "format": desc["format"], "options": desc["options"], "exclude_subjects": [person]},
        "train": {"batch_size": 128, "lr": 1e-3, "schedule": "constant"},
        "transfer": {"shots": {"by": "balanced"}, "head": {"epochs": 10, "stride": 16, "freeze": "all"}},
    }, "bench_terrain_switching: population head")
    with quiet_lightning(), quiet_messages("exotask.workflows"):
        transfer(fold_ckpt, "terrain", cfg, out)
    return out / "model.ckpt"


def calibrated_model(population: Path, person: str, data: Path, seed: int, out: Path, cycles: int = 5,
                     method: str = "train") -> Path:
    """The population head calibrated on ``cycles`` gait cycles per terrain of ``person`` (``exotask calibrate``;
    ``method`` offset: nothing trained, each class's logit shifted, ``--method offset``)."""
    if (out / "model.ckpt").is_file():
        return out / "model.ckpt"
    desc = load_model(population).meta["data"]
    raw, task = calibration_settings(population, "terrain", DataSettings(path=str(data), format=desc["format"],
                                                                         options=desc["options"]))
    raw["seed"] = seed
    raw["data"]["subjects"] = [person]
    raw["transfer"]["shots"] = {"cycles": cycles, "keep_overlap": False}
    raw["transfer"]["head"].update({"epochs": 40, "lr": 1e-3, "schedule": "constant", "stride": 2, "method": method})
    with quiet_lightning(), quiet_messages("exotask.workflows"):
        transfer(population, task, parse_config(raw, f"bench_terrain_switching: calibration of {person}"), out)
    return out / "model.ckpt"


def person_recordings(ckpt: Path, person: str, data: Path):
    desc = load_model(ckpt).meta["data"]
    recs, _ = open_data(data, desc["format"], desc["options"])
    return [r for r in recs if r.subject == person]


def trained_samples(ckpt: Path, recs) -> dict[str, np.ndarray]:
    """Per recording id, the samples whose (longest) window overlaps a cycle that trained the terrain head of
    ``ckpt`` (its calibration's own draw, rebuilt from the split record); all False for a head trained on others."""
    loaded = load_model(ckpt)
    record = loaded.meta["tasks"]["terrain"]
    out = {r.recording_id: np.zeros(r.n_samples, dtype=bool) for r in recs}
    if "split" not in record:  # trained by a fit on other people (a joint backbone's own head)
        return out
    spec = parse_split(record["split"])
    if getattr(spec, "by", None) != "cycles":
        return out
    task = loaded.module.tasks["terrain"]
    ws = WindowSet(recs, {"terrain": task}, loaded.pipeline.model_copy(update={"stride": 1}))
    chosen = draw(cycle_intervals(ws, "terrain", spec.contact), spec.per_class, task.class_names(), spec.seed,
                  "gait cycles")
    span = int(ws.spans.max())
    for s0, e0 in zip(chosen.start, chosen.end):
        i = int(np.searchsorted(ws.offsets, s0, side="right") - 1)
        rec = ws.recordings[i]
        lo = int(s0 - ws.offsets[i])
        # a training window ending at the cycle's start reads the span before it; one ending in it, the span after
        out[rec.recording_id][max(lo - span + 1, 0) : int(e0 - ws.offsets[i]) + span - 1] = True
    return out


def stream(ckpt: Path, recs, cache: Path) -> dict[str, np.ndarray]:
    """Per recording id, the terrain probabilities ``(n, 3)`` of every streamed update (NaN before a full
    window), from the model's ONNX export run by StreamPredictor one sample at a time."""
    if cache.is_file():
        with np.load(cache) as z:
            return {k: z[k] for k in z.files}
    onnx = cache.with_suffix(".onnx")
    export_model(ckpt, onnx)
    predictor = StreamPredictor(onnx)
    names = predictor.tasks["terrain"]["class_names"]
    out = {}
    for rec in recs:
        predictor.reset()
        probs = np.full((rec.n_samples, len(names)), np.nan, dtype=np.float32)
        for i, row in enumerate(rec.imu):
            o = predictor.update(row)
            if o is not None and o["window_ok"]:
                probs[i] = [o["terrain_p"][c] for c in names]
        out[rec.recording_id] = probs
    np.savez_compressed(cache, **out)
    return out


def decide(probs: np.ndarray, rule: tuple, rate: float) -> np.ndarray:
    """Per sample, the class decided by a fresh :class:`SwitchRule` over the probabilities, smoothed first by a
    fresh :class:`ProbabilitySmoother` when the rule has a time constant (-1: no output); :data:`UNCERTAIN` where
    the (smoothed) largest probability is below the rule's confidence. The dwell may be one per class (the dwell
    before switching into it)."""
    r = SwitchRule(rule[0], rate, rule[1])
    smoother = ProbabilitySmoother(rule[2], rate, probs.shape[1]) if rule[2] > 0 else None
    out = np.full(probs.shape[0], -1)
    for i in np.flatnonzero(np.isfinite(probs).all(axis=1)):
        p = smoother.step(probs[i]) if smoother is not None else probs[i]
        out[i] = r.step(p)
        if np.max(p) < rule[3]:
            out[i] = UNCERTAIN
    return out


def asserted(dec: np.ndarray) -> np.ndarray:
    """The terrain a controller acts on: the decision, and through an uncertain stretch the last one asserted
    before it (-1 before any)."""
    out = dec.copy()
    for i in np.flatnonzero(dec == UNCERTAIN):
        out[i] = out[i - 1] if i > 0 else -1
    return out


def score(recs, probs: dict[str, np.ndarray], unscored: dict[str, np.ndarray], rule: tuple,
          contact: ContactSettings, window_s: float) -> dict:
    """Delays per transition kind, false switches and minutes of steady walking, accuracy in one terrain and across
    a change, for one model and one rule. The samples around a change (from 1 s before it to its stable switch, or
    3 s after it when missed) are never steady: a late real switch is a delay, not a false switch. With an
    uncertain output, switches and delays are of the asserted terrain (:func:`asserted`: uncertain → the last
    asserted one, so A, uncertain, B is one switch), accuracy is over the samples that assert one, and the share of
    steady samples left uncertain is counted."""
    code = {c: i for i, c in enumerate(CLASSES)}
    delays: list[dict] = []
    false, steady_n, short, unsure, acc = 0, 0, 0, 0, {"one": [0, 0], "span": [0, 0]}
    for rec in recs:
        rate, n = rec.rate, rec.n_samples
        lab = np.array([code.get(v, -1) for v in rec.labels.get("terrain", np.full(n, ""))])
        raw = decide(probs[rec.recording_id], rule, rate)
        dec = asserted(raw)
        bad = unscored[rec.recording_id]
        win, stable = int(round(window_s * rate)), int(round(STABLE_S * rate))
        # the label of each window's every sample: one terrain when the last `win` samples share the label
        change = np.concatenate(([0], np.cumsum(lab[1:] != lab[:-1])))
        start = np.maximum(np.arange(n) - win + 1, 0)
        one = (change == change[start]) & (lab >= 0) & (np.arange(n) >= win - 1)
        span = (change != change[start]) & (lab >= 0)
        ok = (dec >= 0) & ~bad
        for key, sel in (("one", one & ok & (raw >= 0)), ("span", span & ok & (raw >= 0))):
            acc[key][0] += int((dec[sel] == lab[sel]).sum())
            acc[key][1] += int(sel.sum())
        # every foot strike the foot sensor finds (not only those of complete, plausible cycles: the cycle that
        # steps onto the stairs is often dropped as implausible)
        strikes = shifted(contact_events(recording_contact(rec, contact))[1], contact.foot_strike_shift_s, rec)
        around = np.zeros(n, dtype=bool)  # from the search's start to the switch: not steady walking
        for c in np.flatnonzero((lab[1:] != lab[:-1]) & (lab[1:] >= 0)) + 1:
            prev = lab[max(c - int(rate), 0) : c]  # the terrain of the second before: a change between two terrains
            prev = prev[prev >= 0]
            if prev.size == 0 or prev[-1] == lab[c]:
                continue
            a, b = int(prev[-1]), int(lab[c])
            nxt = np.flatnonzero(lab[c:] != b)
            run_end = c + int(nxt[0]) if nxt.size else n
            lo, hi = max(c + int(SEARCH[0] * rate), 0), min(c + int(SEARCH[1] * rate), run_end, n)
            if run_end - c < stable or bad[lo:hi].any():  # too short for a stable switch, or near training: not scored
                short += run_end - c < stable
                around[lo : min(c + int(SEARCH[1] * rate), n)] = True
                continue
            strike = strikes[(strikes >= c) & (strikes < run_end)]
            ref = int(strike[0]) if strike.size else None
            found = None
            for s in range(lo, hi):
                if dec[s] == b and (s == lo or dec[s - 1] != b):
                    stop = min(s + stable, run_end)
                    if stop - s == stable and (dec[s:stop] == b).all():
                        found = s
                        break
            around[lo : found + 1 if found is not None else min(c + int(SEARCH[1] * rate), n)] = True
            delays.append({"kind": f"{CLASSES[a]}→{CLASSES[b]}", "recording": rec.recording_id,
                           "from_strike_ms": None if found is None or ref is None else 1000 * (found - ref) / rate,
                           "from_label_ms": None if found is None else 1000 * (found - c) / rate,
                           "strike_after_label_ms": None if ref is None else 1000 * (ref - c) / rate})
        # steady: the window and the STABLE_S after it in one terrain, away from every change's switch
        ahead = np.minimum(np.arange(n) + stable, n - 1)
        steady = one & (change[ahead] == change) & ok & ~around
        steady[1:] &= ok[:-1]
        switched = np.zeros(n, dtype=bool)
        switched[1:] = (dec[1:] != dec[:-1]) & (dec[:-1] >= 0)
        false += int((switched & steady).sum())
        steady_n += int(steady.sum())
        unsure += int((steady & (raw == UNCERTAIN)).sum())
    minutes = steady_n / recs[0].rate / 60 if recs else 0.0
    return {"delays": delays, "false_switches": false, "steady_minutes": minutes, "short_changes": short,
            "uncertain_steady": unsure / max(steady_n, 1),
            "accuracy_one_terrain": acc["one"][0] / max(acc["one"][1], 1), "windows_one_terrain": acc["one"][1],
            "accuracy_spanning": acc["span"][0] / max(acc["span"][1], 1), "windows_spanning": acc["span"][1]}


def summarise(scores: list[dict], owners: list[str] | None = None) -> dict:
    """Pooled over people: delay distributions (all and per kind), false switches per minute (pooled and the
    worst person), accuracies (mean of people). ``owners``: the person of each score (several calibration seeds
    of one person pooled as one person's; default: one score per person)."""
    owners = owners or [str(i) for i in range(len(scores))]
    delays = [d for s in scores for d in s["delays"]]

    def dist(sel: list[dict], key: str) -> dict:
        v = np.array([d[key] for d in sel if d[key] is not None])
        missed = sum(d["from_label_ms"] is None for d in sel)
        return {"n": len(sel), "missed": missed, "median": float(np.median(v)) if v.size else None,
                "p90": float(np.percentile(v, 90)) if v.size else None}

    kinds = sorted({d["kind"] for d in delays})
    people = list(dict.fromkeys(owners))
    mine = {p: [s for s, o in zip(scores, owners) if o == p] for p in people}
    per_person = [{"false_switches": sum(s["false_switches"] for s in sel),
                   "steady_minutes": sum(s["steady_minutes"] for s in sel),
                   "accuracy_one_terrain": float(np.mean([s["accuracy_one_terrain"] for s in sel])),
                   "delays": [d for s in sel for d in s["delays"]]} for sel in mine.values()]
    per_min = [q["false_switches"] / q["steady_minutes"] for q in per_person if q["steady_minutes"] > 0]
    return {"delay_from_strike": dist(delays, "from_strike_ms"), "delay_from_label": dist(delays, "from_label_ms"),
            "by_kind": {k: dist([d for d in delays if d["kind"] == k], "from_strike_ms") for k in kinds},
            "false_per_minute": sum(s["false_switches"] for s in scores) / max(sum(s["steady_minutes"] for s in scores), 1e-9),
            "false_per_minute_worst": max(per_min) if per_min else None,
            "accuracy_one_terrain": float(np.mean([s["accuracy_one_terrain"] for s in scores])),
            "accuracy_spanning": float(np.mean([s["accuracy_spanning"] for s in scores])),
            "uncertain_steady": float(np.mean([s.get("uncertain_steady", 0.0) for s in scores])),
            "strike_after_label": dist([{**d, "from_label_ms": 0} for d in delays], "strike_after_label_ms"),
            "per_person": [{"false_per_minute": q["false_switches"] / max(q["steady_minutes"], 1e-9),
                            "steady_minutes": q["steady_minutes"], "accuracy_one_terrain": q["accuracy_one_terrain"],
                            "delay_median": dist(q["delays"], "from_strike_ms")["median"]} for q in per_person]}


def chosen_on_others(by_rule: dict[str, list[dict]], owners: list[str], bar_ms: float = BAR_MS
                     ) -> tuple[dict, list[str]]:
    """Each person's rule chosen on the other people only (leave-one-person-out over the dwell rules: no margin,
    smoothing or uncertain output): of the rules whose pooled median delay on the others is within ``bar_ms``,
    the one with the fewest false switches per minute there (none within it: the one with the shortest delay).
    ``owners``: the person of each score (all of a person's calibration seeds are left out together). Returns the
    pooled summary of every person scored under their own choice, and the choices (one per person)."""
    dwell_rules = [r for r in by_rule if RULES[r][1:] == (0.0, 0.0, 0.0)]
    picked, picked_owners, choices = [], [], []
    for person in dict.fromkeys(owners):
        others = [o for o in owners if o != person]
        on_others = {r: summarise([s for s, o in zip(by_rule[r], owners) if o != person], others) for r in dwell_rules}
        within = [r for r, s in on_others.items() if s["delay_from_strike"]["median"] is not None
                  and s["delay_from_strike"]["median"] <= bar_ms]
        best = (min(within, key=lambda r: on_others[r]["false_per_minute"]) if within else
                min(on_others, key=lambda r: on_others[r]["delay_from_strike"]["median"] or np.inf))
        choices.append(best)
        own = [s for s, o in zip(by_rule[best], owners) if o == person]
        picked += own
        picked_owners += [person] * len(own)
    return summarise(picked, picked_owners), choices


def fmt(x, digits=0) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def markdown(summary: dict, args, minutes: float, choices: dict[str, list[str]]) -> list[str]:
    lines = ["# Terrain over time: switch delay, false switches and windows spanning a change, streamed", "",
             f"`{command()}` ({minutes:.1f} min). People {', '.join(args.people)}, each on the"
             + (" joint backbone (gait phase and terrain) of the fold of two" if args.joint else
                " backbone of the leave-one-subject-out fold") + f" that never saw them; calibrated on {args.cycles} cycles per terrain"
             + (" by a shift of each class's logit (nothing trained)" if args.method == "offset" else "") + ", seeds "
             f"{', '.join(map(str, args.seeds))}. Every recording streamed through StreamPredictor one sample per"
             " update; the rules decide from the streamed probabilities. Delay: from the first foot strike of the"
             f" recorded leg on the new terrain to the first decision of it that holds {STABLE_S} s (negative: before"
             " that strike); missed: none within 3 s of the annotated change.", ""]
    for model in summary:
        lines += [f"## {model}", "",
                  "| rule | delay median ms | p90 ms | missed | from the annotated change, median / p90 ms |"
                  " false switches / min (pooled; worst person) | accuracy one terrain % | spanning a change % |"
                  " steady walking uncertain % |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for rule, s in summary[model].items():
            d, dl = s["delay_from_strike"], s["delay_from_label"]
            lines.append(f"| {rule} | {fmt(d['median'])} | {fmt(d['p90'])} | {d['missed']} of {d['n']} |"
                         f" {fmt(dl['median'])} / {fmt(dl['p90'])} | {s['false_per_minute']:.2f};"
                         f" {fmt(s['false_per_minute_worst'], 2)} | {100 * s['accuracy_one_terrain']:.1f} |"
                         f" {100 * s['accuracy_spanning']:.1f} | {100 * s['uncertain_steady']:.1f} |")
        lines += ["", "Per transition kind (rule `none`, then the others' medians): changes, missed, median / p90 ms"
                  " from the first foot strike.", "",
                  "| transition | n | missed | none: median / p90 | " + " | ".join(r for r in summary[model] if r != "none")
                  + " |", "|---|---|---|---|" + "---|" * (len(summary[model]) - 1)]
        base = summary[model]["none"]["by_kind"]
        for kind, k in base.items():
            others = [fmt(summary[model][r]["by_kind"][kind]["median"]) for r in summary[model] if r != "none"]
            lines.append(f"| {kind} | {k['n']} | {k['missed']} | {fmt(k['median'])} / {fmt(k['p90'])} | "
                         + " | ".join(others) + " |")
        lines += ["", "Per person (their calibration seeds pooled): false switches per minute of steady walking (and"
                  " the median delay, ms), per rule.", "",
                  "| rule | " + " | ".join(args.people) + " |", "|---|" + "---|" * len(args.people)]
        for rule, s in summary[model].items():
            lines.append(f"| {rule} | " + " | ".join(f"{q['false_per_minute']:.2f} ({fmt(q['delay_median'])})"
                                                   for q in s["per_person"]) + " |")
        if model in choices:
            lines += ["", f"`{CHOSEN}`: each person scored under the dwell rule chosen on the other people (median"
                      f" delay within {BAR_MS:.0f} ms there, fewest false switches): "
                      + ", ".join(f"{p} {r}" for p, r in zip(args.people, choices[model])) + "."]
        st = summary[model]["none"]["strike_after_label"]
        lines += ["", f"The first foot strike of the recorded leg lies {fmt(st['median'])} ms (median; p90"
                  f" {fmt(st['p90'])}) after the annotated change.", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=None, help="leave-one-subject-out run folders (seed*/model.ckpt)")
    ap.add_argument("--joint", type=Path, default=None,
                    help="instead of --runs: the joint backbones of the shipped per-user calibration"
                         " (experiment.pretrain_dir: subjectsA+B/model.ckpt, pretrained on gait phase and terrain"
                         " without A and B); their own terrain head is the population model, calibrated as the"
                         " calibrated one")
    ap.add_argument("--data", type=Path, default=None, help="the HuGaDB folder (default: the one the models name)")
    ap.add_argument("--people", default=",".join(PEOPLE))
    ap.add_argument("--seeds", default="0", help="calibration seeds (which cycles per terrain)")
    ap.add_argument("--cycles", type=int, default=5, help="gait cycles per terrain that calibrate the head")
    ap.add_argument("--method", choices=["train", "offset"], default="train", help="how they calibrate it: train"
                    " the head (40 epochs), or shift each class's logit (`exotask calibrate --method offset`)")
    ap.add_argument("--rules", default=",".join(RULES))
    ap.add_argument("--out", type=Path, default=Path("results/terrain-switching/work"))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    args.people = args.people.split(",")
    args.seeds = [int(s) for s in args.seeds.split(",")]
    rules = {r: RULES[r] for r in args.rules.split(",")}
    if (args.runs is None) == (args.joint is None):
        raise SystemExit("give --runs (leave-one-subject-out gait-phase runs) or --joint (joint backbones)")
    if args.joint is not None:
        folds = {p: d / "model.ckpt" for d in sorted(args.joint.glob("subjects*")) if (d / "model.ckpt").is_file()
                 for p in d.name.removeprefix("subjects").split("+")}
    else:
        folds = dict(fold_runs(args.runs))
    missing = [p for p in args.people if p not in folds]
    if missing:
        raise SystemExit(f"no model under {args.runs or args.joint} leaves out {', '.join(missing)}")
    start = time.perf_counter()
    scores: dict[str, dict[str, list]] = {"population": {r: [] for r in rules}, "calibrated": {r: [] for r in rules}}
    owners: dict[str, list[str]] = {"population": [], "calibrated": []}  # the person of each score
    for person in args.people:
        fold_meta = load_model(folds[person]).meta
        data = args.data or Path(fold_meta["data"]["path"])
        where = args.out / ("joint" if args.joint else "") / f"subject{person}"
        pop = folds[person] if args.joint else population_model(folds[person], person, data, where / "population")
        recs = person_recordings(pop, person, data)
        contact = ContactSettings.model_validate(fold_meta["tasks"]["gait_phase"]["options"]["contact"])
        window_s = load_model(pop).pipeline.deployed_seconds()
        models = [("population", pop, where / "population.npz")]
        tag = ("" if args.cycles == 5 else f"-k{args.cycles}") + ("" if args.method == "train" else f"-{args.method}")
        models += [("calibrated", calibrated_model(pop, person, data, s, where / f"calibrated{tag}-seed{s}", args.cycles,
                                                   args.method), where / f"calibrated{tag}-seed{s}.npz")
                   for s in args.seeds]
        for name, ckpt, cache in models:
            probs = stream(ckpt, recs, cache)
            unscored = trained_samples(ckpt, recs)
            for rule, spec in rules.items():
                scores[name][rule].append(score(recs, probs, unscored, spec, contact, window_s))
            owners[name].append(person)
            print(f"[{person}] {name} {cache.stem}: streamed and scored", flush=True)
    summary = {m: {r: summarise(v, owners[m]) for r, v in by_rule.items()} for m, by_rule in scores.items()}
    choices = {}
    if len(args.people) > 2:
        for m, by_rule in scores.items():
            summary[m][CHOSEN], choices[m] = chosen_on_others(by_rule, owners[m])
    if args.json:
        atomic_write_text(args.json, json.dumps({"command": command(), "summary": summary, "chosen": choices,
                                                 "people": args.people, "seeds": args.seeds}, indent=1) + "\n")
    emit(markdown(summary, args, (time.perf_counter() - start) / 60, choices), args.write)


if __name__ == "__main__":
    main()
