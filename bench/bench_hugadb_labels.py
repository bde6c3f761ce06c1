"""HuGaDB's terrain labels checked against the signal: the thigh's rotation on every stair segment, and what each
foot did in every swing.

    python bench/bench_hugadb_labels.py [--data ../shared/data/hugadb] [--ckpt [PERSON=]TERRAIN_MODEL ...]
        [--phase-ckpt GAIT_PHASE_MODEL] [--write FILE]

The files are read as published (``fix_labels: false``), left and right thigh alike (right mirrored). For every
run of ``going_up`` or ``going_down`` samples longer than 1.5 s, the ratio of the thigh's angular-rate standard
deviation about its y axis (flexion/extension) to that about its x axis (along the thigh, where gravity lies when
standing): climbing a step the thigh swings through a large flexion, going down far less, so across the shared
people the two labels fall into separate ranges.
A segment labelled ``going_down`` whose ratio is at least the ascents' lower quartile, or labelled ``going_up``
with a ratio at most the descents' upper quartile, is listed: it looks like the middle of the other label's
segments, and its label and its signal disagree.

**The feet.** Every swing of each foot IMU (:func:`exotask.api.swing_displacements`: the foot's rise and
horizontal travel, integrated between its still stances), against the label at the swing's middle. Per person and
foot, travel is taken relative to the median travel of that foot's labelled level-walking swings. A swing goes
*up* (*down*) when the foot rises (falls) at least ``RISE`` m, *short* over at most ``SHORT`` × that level travel
(a stair's tread), and is *level* when it moves less than ``FLAT`` m up or down over at least ``LONG`` × it.
Level walking is contradicted by short swings up or down (a person's level strides can drift 0.2–0.3 m up over a
level travel), a stair label by swings the other way, whatever their travel, or by level ones. At least ``RUN``
such swings in a row under one label (up to ``GAP`` swings that neither fit nor contradict it may lie between
them) are listed, each with the swings around it,
with whether the other foot shows the same within the same seconds.

``--phase-ckpt``: a gait-phase model that never saw those people: its RMSE per terrain on their recordings with
the labels as published and as corrected (the gait-phase labels are the same; which samples count as which
terrain moves).

``--ckpt``: a terrain model that never saw the flagged people (e.g. the population head of
``bench_terrain_switching.py`` for that person; ``PERSON=PATH`` for one person, given once per person): per stair
recording of those people, the share of its labelled stair samples the model calls each terrain, and the same
for each stretch the feet flag (left thigh, ``exotask predict``'s windows).
"""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, hugadb_arguments, phase_error  # noqa: E402

from exotask.api import swing_displacements  # noqa: E402
from exotask.contracts.reader import open_data  # noqa: E402

MIN_S = 1.5
#: the feet's check: a swing rises (falls) when the foot goes RISE m up (down) or more; over SHORT × the level
#: travel or less that is a stair's swing; a level one moves under FLAT m up or down over LONG × it or more; RUN
#: swings that contradict their label in a row are listed
RISE, SHORT, FLAT, LONG, RUN = 0.15, 0.75, 0.10, 0.85, 3
#: at most this many swings that neither fit nor contradict a label in a row inside a listed stretch
GAP = 2


def segments(recs) -> list[dict]:
    """Every stair run of every recording: its recording, label, start (s), duration (s) and rate ratio."""
    out = []
    for rec in recs:
        act = np.asarray(rec.labels["activity"])
        i = 0
        for label, run in itertools.groupby(act):
            n = sum(1 for _ in run)
            if label in ("going_up", "going_down") and n >= MIN_S * rec.rate:
                sd = rec.imu[i : i + n, 3:].std(axis=0)
                out.append({"recording": rec.recording_id, "label": str(label), "start_s": i / rec.rate,
                            "seconds": n / rec.rate, "ratio": float(sd[1] / sd[0])})
            i += n
    return out


def swing_rows(recs) -> list[dict]:
    """Every swing of every foot recording: recording, person, side, start and stop (samples), rise, travel, the
    terrain label at its middle, and its travel relative to the person's foot's median level travel."""
    rows = []
    for rec in recs:
        if rec.foot_imu is None:
            continue
        sw = swing_displacements(rec.foot_imu[:, :3], rec.foot_imu[:, 3:], rec.rate)
        terrain = np.asarray(rec.labels["terrain"])
        rows += [{"recording": rec.recording_id.split(":")[0], "person": rec.subject, "side": rec.side,
                  "rate": rec.rate, "start": int(a), "stop": int(b), "rise": float(z), "travel": float(t),
                  "label": str(terrain[(a + b) // 2])} for a, b, z, t in zip(sw.start, sw.stop, sw.rise, sw.travel)]
    level = level_medians(rows, "travel")
    for r in rows:
        ref = level.get((r["person"], r["side"]))
        r["relative"] = r["travel"] / ref if ref is not None else float("nan")
        r["kind"] = swing_kind(r["rise"], r["relative"])
    return rows


def level_medians(rows: list[dict], key: str) -> dict[tuple[str, str], float]:
    """Per (person, side): the median ``key`` of the foot's swings labelled level walking."""
    level: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        if r["label"] == "level_walking":
            level.setdefault((r["person"], r["side"]), []).append(r[key])
    return {foot: float(np.median(v)) for foot, v in level.items()}


def swing_kind(rise: float, relative: float) -> str:
    """What a swing's rise (m) and relative travel say: "up" or "down" (and "-short" over a stair's travel),
    "level", or "" (none of them)."""
    if abs(rise) >= RISE:
        return ("up" if rise > 0 else "down") + ("-short" if relative <= SHORT else "")
    if relative >= LONG and abs(rise) < FLAT:
        return "level"
    return ""


def contradiction(label: str, kind: str) -> str:
    """How a swing of ``kind`` contradicts a ``label``: "rising", "falling", "level", or "" (it does not). Level
    walking is contradicted only by a stair's short swing (one person's level strides can drift 0.2-0.3 m up
    over a level travel); a stair label by the other direction, whatever the travel, or a level swing."""
    if label == "level_walking":
        return {"up-short": "rising", "down-short": "falling"}.get(kind, "")
    if label in ("stair_ascent", "stair_descent"):
        other = "down" if label == "stair_ascent" else "up"
        if kind.startswith(other):
            return "falling" if other == "down" else "rising"
        return "level" if kind == "level" else ""
    return ""


#: the swing kinds each terrain label expects
EXPECTED = {"level_walking": ("level",), "stair_ascent": ("up", "up-short"), "stair_descent": ("down", "down-short")}


def fits(label: str, kind: str) -> bool:
    """Whether a swing of ``kind`` is what ``label`` expects (a level swing in level walking, one up in an
    ascent, one down in a descent)."""
    return kind in EXPECTED.get(label, ())


def contradicted(rows: list[dict]) -> list[dict]:
    """Stretches of at least RUN swings of one foot contradicting their terrain label in the same way (up to GAP
    swings in a row that neither fit nor contradict it may lie between them, a fitting one ends the stretch), with
    the other foot's agreement."""
    out = []
    key = lambda r: (r["recording"], r["side"])  # noqa: E731
    for (rid, side), group in itertools.groupby(sorted(rows, key=lambda r: (*key(r), r["start"])), key=key):
        sw = list(group)
        i = 0
        while i < len(sw):
            label, kind = sw[i]["label"], contradiction(sw[i]["label"], sw[i]["kind"])
            if not kind:
                i += 1
                continue
            last, n, j = i, 1, i + 1
            while j < len(sw) and sw[j]["label"] == label and not fits(label, sw[j]["kind"]) and j - last <= GAP + 1:
                found = contradiction(label, sw[j]["kind"])
                if found and found != kind:
                    break
                if found:
                    last, n = j, n + 1
                j += 1
            if n >= RUN:
                part = sw[i : last + 1]
                out.append({"recording": rid, "person": sw[i]["person"], "side": side, "label": label, "kind": kind,
                            "start": part[0]["start"], "stop": part[-1]["stop"], "rate": sw[i]["rate"], "swings": n,
                            "rise": float(np.median([r["rise"] for r in part])),
                            "relative": float(np.median([r["relative"] for r in part]))})
            i = last + 1
    recorded = {(r["recording"], r["side"]) for r in rows}
    for s in out:
        other = "right" if s["side"] == "left" else "left"
        s["both_feet"] = ("yes" if any(o["recording"] == s["recording"] and o["side"] == other and o["kind"] == s["kind"]
                                       and o["start"] < s["stop"] and s["start"] < o["stop"] for o in out)
                          else "no" if (s["recording"], other) in recorded else "not recorded")
    return out


def foot_lines(rows: list[dict], flagged: list[dict]) -> list[str]:
    """The feet's check as markdown: each label's swings, then the contradicted stretches."""
    lines = ["", "## The feet: each swing's rise and travel", "",
             f"{len(rows)} swings of {len({(r['recording'], r['side']) for r in rows})} foot recordings (left and"
             " right, as published). Travel relative to the median travel of the same person's same foot in"
             " labelled level walking.", "",
             "| label at the swing's middle | swings | rise m, 5th / 50th / 95th | relative travel, 5th / 50th / 95th"
             " | up, short / up / down, short / down / level / none % |", "|---|---|---|---|---|"]
    for label in ("level_walking", "stair_ascent", "stair_descent"):
        sel = [r for r in rows if r["label"] == label]
        if not sel:
            continue
        rise = np.percentile([r["rise"] for r in sel], [5, 50, 95])
        rel = np.nanpercentile([r["relative"] for r in sel], [5, 50, 95])
        kinds = [100 * np.mean([r["kind"] == k for r in sel]) for k in ("up-short", "up", "down-short", "down", "level", "")]
        lines.append(f"| {label} | {len(sel)} | {rise[0]:+.2f} / {rise[1]:+.2f} / {rise[2]:+.2f} | {rel[0]:.2f} /"
                     f" {rel[1]:.2f} / {rel[2]:.2f} | " + " / ".join(f"{k:.1f}" for k in kinds) + " |")
    lines += ["", f"Stretches of at least {RUN} swings of one foot that contradict their label (up or down: at least"
              f" {RISE} m, short: over at most {SHORT} × the level travel; level: under {FLAT} m over at least {LONG} ×;"
              " level walking is contradicted by short swings up or down, a stair label by swings the other way or"
              " level ones):", "",
              "| recording | foot | seconds | file rows | label | the swings | swings | median rise m | median"
              " relative travel | the other foot too |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {s['recording']} | {s['side']} | {s['start'] / s['rate']:.1f}–{s['stop'] / s['rate']:.1f} |"
              f" {s['start']}–{s['stop']} | {s['label']} | {s['kind']} | {s['swings']} | {s['rise']:+.2f} |"
              f" {s['relative']:.2f} | {s['both_feet']} |" for s in flagged] or ["| none |" + " |" * 9]
    lines += ["", "Median rise of each person's foot in labelled level walking, m: " + "; ".join(
        f"{p} {side} {v:+.2f}" for (p, side), v in sorted(level_medians(rows, "rise").items())) + "."]
    for s in flagged:
        sw = sorted((r for r in rows if r["recording"] == s["recording"] and r["side"] == s["side"]),
                    key=lambda r: r["start"])
        at = [i for i, r in enumerate(sw) if s["start"] <= r["start"] < s["stop"]]
        lines += ["", f"The swings of {s['recording']}, {s['side']} foot, around {s['start'] / s['rate']:.1f}–"
                  f"{s['stop'] / s['rate']:.1f} s (two before and after):", "",
                  "| seconds | label | rise m | relative travel | kind |", "|---|---|---|---|---|"]
        lines += [f"| {r['start'] / r['rate']:.2f}–{r['stop'] / r['rate']:.2f} | {r['label'] or '-'} | {r['rise']:+.2f} |"
                  f" {r['relative']:.2f} | {r['kind'] or '-'} |" for r in sw[max(at[0] - 2, 0) : at[-1] + 3]]
    return lines


def model_check(ckpt: Path, recs, people: set[str], stretches: list[dict]) -> list[str]:
    """Per stair recording of ``people`` (left thigh): the model's terrain shares on its labelled stair samples,
    and on each of ``stretches`` (the feet's flagged stretches of those people)."""
    from exotask.model.checkpoint import load_model
    from exotask.workflows.predict import predict_recording

    loaded = load_model(ckpt)
    classes = loaded.module.tasks["terrain"].class_names()
    lines = ["", f"What `{ckpt}` (a terrain model that never saw {', '.join(sorted(people))}) calls the labelled stair"
             " samples and the stretches the feet flag: share of each terrain %.", "",
             "| recording | samples | label | count | " + " | ".join(classes) + " |",
             "|---|---|---|---|" + "---|" * len(classes)]
    for rec in recs:
        if rec.subject not in people or rec.side != "left":
            continue
        terrain = np.asarray(rec.labels["terrain"])
        columns, has = predict_recording(loaded, rec, ["terrain"])
        parts = [("labelled stairs", label, has & (terrain == label)) for label in ("stair_ascent", "stair_descent")]
        for s in stretches:
            if s["recording"] == rec.recording_id and s["side"] == "left":
                m = np.zeros(rec.n_samples, dtype=bool)
                m[s["start"] : s["stop"]] = True
                parts.append((f"flagged {s['start'] / rec.rate:.1f}–{s['stop'] / rec.rate:.1f} s ({s['kind']})",
                              s["label"], has & m))
        for what, label, m in parts:
            if m.any():
                pred = columns["terrain"][m]
                lines.append(f"| {rec.recording_id} | {what} | {label} | {int(m.sum())} | "
                             + " | ".join(f"{100 * np.mean(pred == c):.0f}" for c in classes) + " |")
    return lines


def phase_check(ckpt: Path, data: Path, people: set[str]) -> list[str]:
    """A gait-phase model's circular RMSE per terrain on the recordings of ``people``, with the labels as published
    and as corrected."""
    from exotask.model.checkpoint import load_model
    from exotask.workflows.predict import predict_recording, true_columns

    loaded = load_model(ckpt)
    options = dict(loaded.meta["data"]["options"])
    terrains = ("level_walking", "stair_ascent", "stair_descent")
    lines = ["", f"`{ckpt}` (a gait-phase model that never saw {', '.join(sorted(people))}): RMSE % of the cycle per"
             " terrain on their recordings (samples).", "",
             "| labels | " + " | ".join(terrains) + " |", "|---|" + "---|" * len(terrains)]
    for fix in (False, True):
        recs, _ = open_data(data, "hugadb", {**options, "fix_labels": fix})
        errors: dict[str, list[np.ndarray]] = {t: [] for t in terrains}
        for rec in recs:
            if rec.subject not in people:
                continue
            columns, has = predict_recording(loaded, rec, ["gait_phase"])
            true = true_columns(loaded, rec, ["gait_phase"])["gait_phase_true"].astype(float)
            pred = columns["gait_phase"].astype(float)
            m = has & np.isfinite(true) & np.isfinite(pred)
            e = phase_error(pred[m], true[m])
            terrain = np.asarray(rec.labels["terrain"])[m]
            for t in terrains:
                errors[t].append(e[terrain == t])
        cells = []
        for t in terrains:
            e = np.concatenate(errors[t]) if errors[t] else np.zeros(0)
            cells.append(f"{np.sqrt(np.mean(e ** 2)):.2f} ({e.size})" if e.size else "-")
        lines.append(f"| {'corrected' if fix else 'as published'} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", action="append", default=[], help="a terrain model that never saw the flagged people"
                    " ([PERSON=]PATH; once per person)")
    ap.add_argument("--phase-ckpt", type=Path, default=None, help="a gait-phase model that never saw them")
    args = hugadb_arguments(__doc__, ap)
    start = time.perf_counter()
    recs = []
    for side in ("left", "right"):
        got, _ = open_data(args.data, "hugadb", {"side": side, "fix_labels": False,
                                                "activities": ["walking", "various"]})
        recs += got
    segs = segments(recs)
    by = {k: np.array([s["ratio"] for s in segs if s["label"] == k]) for k in ("going_up", "going_down")}
    up_q1, down_q3 = float(np.percentile(by["going_up"], 25)), float(np.percentile(by["going_down"], 75))
    odd = [s for s in segs if (s["label"] == "going_down" and s["ratio"] >= up_q1)
           or (s["label"] == "going_up" and s["ratio"] <= down_q3)]
    lines = ["# HuGaDB's stair labels against the thigh's rotation", "",
             f"Measured with `{command()}` ({{seconds}} s): {len(segs)} stair segments of at"
             f" least {MIN_S} s in {len(recs)} thigh recordings (left and right, as published).", "",
             "| label | segments | ratio 5th / 50th / 95th percentile |", "|---|---|---|"]
    for k, v in by.items():
        p = np.percentile(v, [5, 50, 95])
        lines.append(f"| {k} | {v.size} | {p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f} |")
    lines += ["", f"Segments that look like the other label's: going_down with a ratio ≥ {up_q1:.2f} (the ascents' lower"
              f" quartile), going_up with one ≤ {down_q3:.2f} (the descents' upper quartile):", "",
              "| recording | label | start s | seconds | ratio |", "|---|---|---|---|---|"]
    lines += [f"| {s['recording']} | {s['label']} | {s['start_s']:.1f} | {s['seconds']:.1f} | {s['ratio']:.2f} |"
              for s in odd] or ["| none | | | | |"]
    people = {r.subject for r in recs if r.recording_id in {s["recording"] for s in odd}}  # of the flagged segments
    rows = swing_rows(recs)
    flagged = contradicted(rows)
    lines += foot_lines(rows, flagged)
    stretches = [s for s in flagged if s["both_feet"] != "no"]  # the other foot agrees, or there is none
    everyone = people | {s["person"] for s in stretches}
    for spec in args.ckpt:
        who, _, path = spec.partition("=")
        if not who.isdigit():  # a plain path, "=" in it or not
            who, path = "", spec
        mine = {who} if who else everyone
        if mine & everyone:
            lines += model_check(Path(path), recs, mine & everyone, [s for s in stretches if s["person"] in mine])
    if args.phase_ckpt is not None and people:
        lines += phase_check(args.phase_ckpt, args.data, people)
    lines[2] = lines[2].replace("{seconds}", f"{time.perf_counter() - start:.0f}")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
