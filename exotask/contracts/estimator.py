"""The phase-estimator contract: gait-phase methods that exotask does not learn (an adaptive oscillator, the time
since the last foot strike, ...), so that they run on the same people and samples as exotask's models.

An estimator is a subclass of :class:`PhaseEstimator`, published under the entry-point group
``exotask.estimators`` (name = :attr:`PhaseEstimator.name`). Its parameters are fit on the training people
(:meth:`PhaseEstimator.fit`, default: none), then it is **causal**: :meth:`PhaseEstimator.update` sees one sample at
a time, with its time stamp, and answers the gait phase in % of the cycle for that sample, or None while it
warms up (an oscillator locking on, a first stride not yet seen). :meth:`PhaseEstimator.run` plays a whole
recording through it. No torch here: an estimator runs where a controller does.

The phase follows exotask's labels (:func:`exotask.gait.contact.phase_labels`): 0 % at foot-off, the foot strike
at ``strike_percent`` (40 % by default), 100 % at the next foot-off.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from .checks import class_violations
from .options import NoOptions

#: what an estimator may read of a recording at each sample
STREAMS = ("imu", "foot_imu", "contact")


class PhaseEstimator(ABC):
    """Base class of every gait-phase estimator that exotask does not train.

    Class attributes: ``name`` (the entry-point name), ``description`` (one line), ``needs`` (which of
    :data:`STREAMS` it reads: ``imu`` the thigh IMU, ``foot_imu``, ``contact``) and ``Options`` (a pydantic
    model). Built as ``Estimator(options)``; ``self.options`` holds them validated.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    needs: ClassVar[tuple[str, ...]] = ("imu",)
    Options: ClassVar[type[BaseModel]] = NoOptions

    def __init__(self, options: BaseModel | Mapping[str, Any] | None = None):
        if isinstance(options, BaseModel):
            options = options.model_dump()
        self.options = self.Options.model_validate(dict(options or {}))

    def fit(self, recordings: list, phases: list[np.ndarray]) -> None:  # noqa: B027 (optional: nothing to fit by default)
        """Fit the estimator's parameters on training recordings and their phase labels (``(n,)`` in %, NaN where
        unlabelled). Default: nothing to fit."""

    @abstractmethod
    def reset(self, rate: float) -> None:
        """Forget the stream: the next :meth:`update` is the first sample of a recording at ``rate`` Hz."""

    @abstractmethod
    def update(self, t: float, sample: Mapping[str, np.ndarray]) -> float | None:
        """The gait phase (% of the cycle, [0, 100)) at time ``t`` (seconds) after this sample, from it and the
        samples before it only. ``sample`` holds one value per stream of :attr:`needs` (``imu`` and ``foot_imu``:
        ``(6,)`` acc m/s², gyro rad/s; ``contact``: 0 or 1). None while warming up."""

    def run(self, recording) -> np.ndarray:
        """The phase at every sample of ``recording`` (``(n,)``, NaN while warming up), causally, after a reset."""
        missing = [s for s in self.needs if getattr(recording, s, None) is None]
        if missing:
            from ..errors import DataError

            raise DataError(f"{recording.source}: estimator {self.name} needs {', '.join(missing)}, which the"
                            " recording does not have")
        self.reset(recording.rate)
        streams = {s: getattr(recording, s) for s in self.needs}
        out = np.full(recording.n_samples, np.nan)
        for i in range(recording.n_samples):
            phase = self.update(i / recording.rate, {s: v[i] for s, v in streams.items()})
            if phase is not None:
                out[i] = phase
        return out


def estimator_violations(obj: object, entry_name: str) -> list[str]:
    """What is wrong with an object published as estimator ``entry_name`` (empty: it honours the contract)."""
    problems = class_violations(obj, PhaseEstimator, "exotask.api.PhaseEstimator", entry_name, ("name", "description"))
    if not problems:
        unknown = [s for s in getattr(obj, "needs", ()) if s not in STREAMS]
        if unknown:
            problems.append(f"needs {', '.join(unknown)}, not among {', '.join(STREAMS)}")
    return problems
