"""``exotask tasks``: the plugins found, through their entry-point groups."""

from __future__ import annotations

import json
from typing import Any

import typer

from . import render
from .app import app


def task_rows(registry) -> list[dict[str, Any]]:
    """One row per task plugin of ``registry``: usable (its attach block, outputs, metrics, needs), claimed by
    several distributions, or broken (why)."""
    rows = []
    for name in registry.names():
        e = registry.entries[name]
        cls = e.cls
        rows.append({"name": name, "distribution": e.distribution, "version": e.version, "attach": cls.attach,
                     "outputs": cls.outputs, "metrics": sorted(cls().metrics()), "requires": sorted(cls.requires),
                     "description": cls.description, "status": "ok"})
    for name, owners in registry.conflicts.items():
        rows.append({"name": name, "distribution": " & ".join(o.distribution for o in owners),
                     "version": " & ".join(o.version for o in owners),
                     "status": "conflict: claimed by several distributions"})
    for e in registry.broken:
        rows.append({"name": e.name, "distribution": e.distribution, "version": e.version,
                     "status": f"broken: {e.error}"})
    return rows


@app.command("tasks")
def tasks_cmd(as_json: bool = typer.Option(False, "--json", help="print machine-readable JSON")) -> None:
    """List every task plugin found in the `exotask.tasks` entry-point group, and any broken ones; then the
    dataset readers of `exotask.datasets` and the loss weightings of `exotask.weightings`."""
    from ..contracts.registry import discover_readers, discover_tasks, discover_weightings

    rows = task_rows(discover_tasks())
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    render.task_table(rows)
    render.plugin_group("Dataset readers (data.format / --format, entry-point group exotask.datasets; options:"
                        " `exotask data formats`):", discover_readers())
    render.plugin_group("Loss weightings (train.weighting, entry-point group exotask.weightings):",
                        discover_weightings())
