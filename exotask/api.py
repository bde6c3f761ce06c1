"""exotask's public plugin API: everything a task plugin or a dataset reader imports, in one place.

``from exotask.api import Task, TaskLabels, mlp_head, Recording, CONTACT`` is all a plugin needs
(docs/how-to/write-a-task-plugin.md). The names here are stable across releases; the modules behind them may move. Names are
loaded on first use, so a dataset reader that imports ``DatasetReader`` does not pull in torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name → the module that defines it
_HOME = {
    # the task contract
    "Task": "exotask.contracts.task",
    "TaskLabels": "exotask.contracts.task",
    "mlp_head": "exotask.contracts.task",
    "output_layer": "exotask.contracts.task",
    "contract_violations": "exotask.contracts.task",
    "ClassificationTask": "exotask.model.classification",
    "NoOptions": "exotask.contracts.options",
    # the loss-weighting contract
    "LossWeighting": "exotask.contracts.weighting",
    "weighting_violations": "exotask.contracts.weighting",
    # the phase-estimator contract (gait-phase methods exotask does not train)
    "PhaseEstimator": "exotask.contracts.estimator",
    "estimator_violations": "exotask.contracts.estimator",
    # the dataset-reader contract
    "DatasetReader": "exotask.contracts.reader",
    "reader_violations": "exotask.contracts.reader",
    # recordings and what they provide
    "Recording": "exotask.recordings.recording",
    "IMU_CHANNELS": "exotask.recordings.recording",
    "GRAVITY": "exotask.recordings.recording",
    "IMU": "exotask.recordings.recording",
    "CONTACT": "exotask.recordings.recording",
    "label_capability": "exotask.recordings.recording",
    # helpers for readers
    "read_csv_folder": "exotask.recordings.csvformat",
    "regrid": "exotask.recordings.gaps",
    "GapReport": "exotask.recordings.gaps",
    "FaultSettings": "exotask.recordings.faults",
    "find_faults": "exotask.recordings.faults",
    "apply_faults": "exotask.recordings.faults",
    "cached": "exotask.recordings.cache",
    "SynthSettings": "exotask.recordings.synth",
    "generate": "exotask.recordings.synth",
    # gait events, for contact-based tasks
    "ContactSettings": "exotask.gait.contact",
    "GaitCycles": "exotask.gait.contact",
    "recording_contact": "exotask.gait.contact",
    "recording_cycles": "exotask.gait.contact",
    "phase_labels": "exotask.gait.contact",
    "FootEventSettings": "exotask.gait.foot_imu",
    "Swings": "exotask.gait.displacement",
    "swing_displacements": "exotask.gait.displacement",
    # metrics
    "CircularRMSE": "exotask.model.metrics",
    "BalancedAccuracy": "exotask.model.metrics",
    "circular_rmse": "exotask.model.metrics",
    "circular_difference": "exotask.model.metrics",
    # errors a plugin raises
    "ExotaskError": "exotask.errors",
    "DataError": "exotask.errors",
    "ConfigError": "exotask.errors",
    "PluginError": "exotask.errors",
}
#: names whose attribute in the home module differs
_ATTR = {"read_csv_folder": "read_folder"}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'exotask.api' has no attribute {name!r}; the plugin API is: {', '.join(__all__)}")
    value = getattr(importlib.import_module(home), _ATTR.get(name, name))
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from .contracts.estimator import PhaseEstimator, estimator_violations
    from .contracts.options import NoOptions
    from .contracts.reader import DatasetReader, reader_violations
    from .contracts.task import Task, TaskLabels, contract_violations, mlp_head, output_layer
    from .contracts.weighting import LossWeighting, weighting_violations
    from .errors import ConfigError, DataError, ExotaskError, PluginError
    from .gait.contact import ContactSettings, GaitCycles, phase_labels, recording_contact, recording_cycles
    from .gait.displacement import Swings, swing_displacements
    from .gait.foot_imu import FootEventSettings
    from .model.classification import ClassificationTask
    from .model.metrics import BalancedAccuracy, CircularRMSE, circular_difference, circular_rmse
    from .recordings.cache import cached
    from .recordings.csvformat import read_folder as read_csv_folder
    from .recordings.faults import FaultSettings, apply_faults, find_faults
    from .recordings.gaps import GapReport, regrid
    from .recordings.recording import CONTACT, GRAVITY, IMU, IMU_CHANNELS, Recording, label_capability
    from .recordings.synth import SynthSettings, generate
