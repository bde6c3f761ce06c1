"""The loss-weighting strategy of a fit, built from ``train.weighting`` through the entry-point group
``exotask.weightings``, and what a checkpoint records of it (so evaluate, transfer and resume rebuild it). No
strategy named: the module sums the tasks' losses itself."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..contracts.registry import PluginRegistry, discover_weightings
from ..contracts.weighting import LossWeighting
from ..errors import CheckpointError, PluginError
from .specs import WeightingSettings


def build_weighting(settings: WeightingSettings | None, tasks: Sequence[str], source: str,
                    registry: PluginRegistry | None = None) -> tuple[LossWeighting | None, dict[str, Any] | None]:
    """The strategy for ``tasks`` (their order is the order of its per-task parameters) and its checkpoint
    record, (None, None) when no strategy is named (the losses are summed); an unknown or broken strategy, or bad
    options, is one line naming ``source``."""
    if settings is None:
        return None, None
    registry = registry or discover_weightings()
    entry = registry.get(settings.name)
    weighting = registry.build(settings.name, settings.options, source, prefix="train.weighting.options.",
                               args=(list(tasks),))
    record = {"name": settings.name, "options": weighting.options.model_dump(mode="json"), "tasks": list(tasks),
              "distribution": entry.distribution, "version": entry.version, "class": entry.target}
    return weighting, record


def weighting_of_record(record: dict[str, Any] | None, source: str,
                        registry: PluginRegistry | None = None) -> LossWeighting | None:
    """The strategy a checkpoint's description names (None for checkpoints made before strategies existed:
    their fits summed the losses)."""
    if not record:
        return None
    try:
        weighting, _ = build_weighting(WeightingSettings(name=record["name"], options=record["options"]),
                                       record["tasks"], source, registry)
    except PluginError as exc:
        raise CheckpointError(
            f"{source} was trained with the loss weighting '{record['name']}' from {record['distribution']}"
            f" {record['version']} (pip install {record['distribution']}), which is not usable here: {exc}") from None
    return weighting
