"""How the commands show what they did: tables and report lines, apart from parsing the command line and from the
workflows that compute what is shown."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from .app import out_console, say


def run_report(result, protocol: str) -> None:
    """The last lines of a training command: test metrics with the split named, and the run folder (from the
    process that wrote it: the command returns before this on the other ranks of data-parallel training)."""
    test = "  ".join(f"{k} {v:.4g}" for k, v in result.metrics["test"].items())
    before = result.metrics.get("before_calibration")
    if before:  # a calibration: the head as it came, on the same test windows
        say("Before calibration: " + "  ".join(f"{k} {v:.4g}" for k, v in before.items()))
    if test:
        say(f"Test ({protocol}): {test}")
    else:  # every labelled window trained (transfer --balanced): the test is on other recordings
        say(f"Trained on {protocol}; no test windows left: test it on other recordings (exotask evaluate --ckpt"
            f" {result.out}/model.ckpt --data DIR, or exotask calibrate for a new wearer)")
    for key, groups in result.metrics.items():
        if key.startswith("test_by_") and groups:
            cells = ["  ".join(f"{k} {v:.4g}" for k, v in row.items() if k != "windows") for row in groups.values()]
            say(f"  by {key.removeprefix('test_by_')}: " + "; ".join(f"{g}: {c}" for g, c in zip(groups, cells)))
    say(f"Run folder: {result.out} ({result.seconds:.0f} s)")


def task_table(rows: list[dict[str, Any]]) -> None:
    """``exotask tasks``: one row per task plugin (ok, conflicting or broken), then a line per usable task."""
    table = Table(title="exotask tasks", show_lines=False)
    for col in ("name", "distribution", "version", "attach", "outputs", "metrics", "status"):
        table.add_column(col, overflow="fold")
    for r in rows:
        table.add_row(r["name"], r["distribution"], r["version"], r.get("attach", "-"), r.get("outputs", "-"),
                      ", ".join(r.get("metrics", [])) or "-", r["status"])
    out_console.print(table)
    for r in rows:
        if r["status"] == "ok":
            say(f"  {r['name']}: {r['description']} (needs: {', '.join(r['requires']) or 'imu only'})")


def plugin_group(title: str, registry) -> None:
    """One line per plugin of an entry-point group (its description, distribution and version), then its broken
    entries."""
    say(title)
    for name in registry.names():
        e = registry.entries[name]
        say(f"  {name}: {e.cls.description} ({e.distribution} {e.version})")
    for e in registry.broken:
        say(f"  {e.name}: broken: {e.error} ({e.distribution} {e.version})")


def reader_formats(registry) -> None:
    """``exotask data formats``: every reader with its file patterns and its options' defaults."""
    for name in registry.names():
        e = registry.entries[name]
        say(f"{name} ({e.distribution} {e.version}): {e.cls.description}; files {', '.join(e.cls.patterns)}")
        for field, info in e.cls.Options.model_fields.items():
            default = info.get_default(call_default_factory=True)
            shown = default.model_dump(mode="json") if hasattr(default, "model_dump") else default
            say(f"    --option {field}=...  (default {shown!r}){': ' + info.description if info.description else ''}")
    for e in registry.broken:
        say(f"{e.name} ({e.distribution} {e.version}): broken: {e.error}")


def inspect_report(report: dict[str, Any]) -> None:
    """``exotask data inspect``: a table per subject, the mounting table, the excluded recordings."""
    by = report["group_by"]
    by_subject: dict[str, list[dict]] = {}
    for r in report["recordings"]:
        by_subject.setdefault(r["subject"], []).append(r)
    say(f"{report['path']} ({report['format']}): {len(report['recordings'])} recordings of {len(by_subject)} subjects,"
        f" {len(report['excluded'])} excluded")
    for subject, rows in sorted(by_subject.items()):
        table = Table(title=f"subject {subject}", title_justify="left")
        for col in ("recording", "s", "Hz", f"samples per {by}", f"cycles per {by}", "stance median [min, max]",
                    "faults / actions"):
            table.add_column(col, overflow="fold")
        for r in rows:
            terr = ", ".join(f"{k} {v}" for k, v in r["samples_per_label"].get(by, {}).items()) or "-"
            cyc = ", ".join(f"{k} {v}" for k, v in r.get("cycles_per_group", {}).items()) or "-"
            stance = ", ".join(f"{k} {m:.2f} [{lo:.2f}, {hi:.2f}]" for k, (m, lo, hi) in r.get("stance_fraction", {}).items()) or "-"
            masked = f"; {r['masked_cycles']} implausible cycles masked" if r.get("masked_cycles") else ""
            table.add_row(r["recording"], f"{r['seconds']:.0f}", f"{r['rate_hz']:g}", terr, cyc, stance,
                          ("; ".join(r["faults"]) or "none") + masked)
        out_console.print(table)
    mounting(report["mounting"])
    if report["excluded"]:
        table = Table(title="excluded recordings", title_justify="left")
        table.add_column("recording")
        table.add_column("why", overflow="fold")
        for rid, why in report["excluded"].items():
            table.add_row(rid, why)
        out_console.print(table)
    if "frame" in report:
        frame_match(report["frame"])


def frame_match(f: dict[str, Any]) -> None:
    """``data inspect --against``: the axis map that brings the data into the model's frame, or that they agree."""
    shown = lambda v: "[" + ",".join(map(str, v)) + "]" if isinstance(v, list) else str(v)  # noqa: E731
    given = ", ".join(f"{k}={shown(v)}" for k, v in f["options"].items() if k in ("axes", "mirror"))
    read = f" (read with {given})" if given else ""
    if f["agree"]:
        say(f"Sensor frame: the data{read} and the model {f['against']} agree ({f['angle_deg']:.0f}° apart, within"
            " the usual spread of mounting between people); no axis map needed")
    else:
        say(f"Sensor frame: the data{read} is turned {f['angle_deg']:.0f}° from the model {f['against']}'s frame:"
            f" read it with -o axes={f['axes']} ({f['residual_deg']:.0f}° remain, the spread of mounting between"
            " people)")
    if f["residual_deg"] > 30:
        say(f"The remaining {f['residual_deg']:.0f}° is more than people's mounting differs: the sensor may sit on"
            f" another segment or at an angle; the full rotation is -o axes={f['matrix']}")


def mounting(report: dict[str, Any]) -> None:
    """The per-person mounting table of ``data inspect`` and one line per flag."""
    rows = report["subjects"]
    table = Table(title=f"sensor mounting per person (gravity while {report['posture']}; angular rate in gait"
                  " cycles)", title_justify="left")
    for col in ("subject", "posture samples", "gravity in sensor frame", "° from the others'", "swing axis ° from"
                " the others'", "rate spread rad/s", "× the others'", "flag"):
        table.add_column(col, overflow="fold")
    for m in rows:
        g = "-" if m["gravity"] is None else "(" + ", ".join(f"{v:+.2f}" for v in m["gravity"]) + ")"
        table.add_row(m["subject"], str(m["posture_samples"]), g, "-" if m["angle_deg"] is None else f"{m['angle_deg']:.1f}",
                      "-" if m.get("axis_deg") is None else f"{m['axis_deg']:.1f}",
                      "-" if m["rate_spread"] is None else f"{m['rate_spread']:.2f}",
                      "-" if m["rate_ratio"] is None else f"{m['rate_ratio']:.2f}", "; ".join(m["flags"]) or "ok")
    out_console.print(table)
    if not any(m["gravity"] is not None for m in rows):
        say(f"No still samples labelled {report['posture']}: mounting not estimated (--posture LABEL=VALUE names the"
            " calibration posture)")
    for m in rows:
        for flag in m["flags"]:
            say(f"subject {m['subject']}: {flag}")
