"""Lost samples of wireless IMUs: put values on the uniform grid of their packet counter (or time column).

Short gaps are filled by linear interpolation; longer ones are filled too but flagged, so callers mask them
(or split the recording there). The time axis is never silently shifted: sample ``i`` of the result is
counter value ``counter[0] + i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataError


@dataclass(frozen=True)
class GapReport:
    first: int  # counter value of sample 0
    lost: int  # samples that were missing in all
    gaps: int  # number of gaps
    long_gaps: int  # gaps longer than the fill limit
    filled: np.ndarray  # (n,) bool: the sample was interpolated
    too_long: np.ndarray  # (n,) bool: inside a gap longer than the fill limit
    repeated: int = 0  # samples dropped because their counter repeated the previous one (retransmissions)

    def note(self, rate: float) -> str:
        parts = []
        if self.repeated:
            parts.append(f"{self.repeated} repeated sample(s) (retransmitted packets) dropped")
        if self.lost:
            parts.append(f"{self.lost} lost samples ({self.lost / rate:.2f} s) in {self.gaps} gaps filled by"
                         f" interpolation; {self.long_gaps} gap(s) longer than the fill limit masked")
        return "; ".join(parts) or "no lost samples"


def regrid(counter: np.ndarray, values: np.ndarray, max_fill: int, source: str = "recording") -> tuple[np.ndarray, GapReport]:
    """Values ``(m, c)`` at integer ``counter`` positions → ``(n, c)`` on every counter value from first to last.

    A sample whose counter repeats the previous one (a retransmitted packet) is dropped and counted
    (``GapReport.repeated``); a counter that goes back is an error naming the row."""
    counter = np.asarray(counter)
    values = np.asarray(values)
    if counter.size == 0:
        raise DataError(f"{source}: no samples")
    step = np.diff(counter)
    if np.any(step < 0):
        i = int(np.flatnonzero(step < 0)[0]) + 1
        raise DataError(f"{source}: packet counter goes back at row {i + 1} ({counter[i - 1]} then {counter[i]})")
    repeated = int(np.sum(step == 0))
    if repeated:
        keep = np.concatenate(([True], step != 0))
        counter, values = counter[keep], values[keep]
        step = np.diff(counter)
    c = (counter - counter[0]).astype(np.int64)
    n = int(c[-1]) + 1
    grid = np.arange(n)
    out = np.empty((n, values.shape[1]), dtype=np.float64)
    for k in range(values.shape[1]):
        out[:, k] = np.interp(grid, c, values[:, k])
    present = np.zeros(n, dtype=bool)
    present[c] = True
    filled = ~present
    too_long = np.zeros(n, dtype=bool)
    big = np.flatnonzero(step - 1 > max_fill)
    for i in big:
        too_long[c[i] + 1 : c[i + 1]] = True
    n_gaps = int(np.sum(step > 1))
    return out, GapReport(int(counter[0]), int(filled.sum()), n_gaps, int(big.size), filled, too_long, repeated)
