"""Which process of data-parallel training this is, without importing torch (the data tools run without it)."""

from __future__ import annotations

import sys


def is_rank_zero() -> bool:
    """Whether this process writes outputs and speaks: always, except the non-zero ranks of data-parallel training
    (Lightning's rank, set from the launcher's environment or by the strategy; one process while Lightning is not
    loaded)."""
    if "lightning" not in sys.modules:
        return True
    from lightning.pytorch.utilities import rank_zero_only

    return getattr(rank_zero_only, "rank", 0) == 0
