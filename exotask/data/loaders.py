"""Lightning/PyTorch loaders over a :class:`~exotask.data.windowset.WindowSet`: each item is a whole batch, so
windows are built vectorised, per batch."""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
from torch.utils.data import (BatchSampler, DataLoader, Dataset, RandomSampler, Sampler, SequentialSampler,
                              WeightedRandomSampler)

from .splits import Split
from .windowset import WindowSet


class WindowBatches(Dataset):
    """A map-style dataset whose items are whole batches: it is indexed with a list of positions."""

    def __init__(self, windows: WindowSet, indices: np.ndarray):
        self.windows = windows
        self.indices = np.asarray(indices, dtype=np.int64)

    def __len__(self) -> int:
        return int(self.indices.size)

    def __getitem__(self, positions) -> dict:
        return self.windows.batch(self.indices[np.asarray(positions, dtype=np.int64)])


def _batched(ds: Dataset, order: Sampler, batch_size: int, num_workers: int) -> DataLoader:
    """A DataLoader handing ``ds`` (indexed by a list of positions, one item = one whole batch) the positions
    ``order`` yields, ``batch_size`` at a time."""
    return DataLoader(ds, sampler=BatchSampler(order, batch_size, drop_last=False), batch_size=None,
                      num_workers=num_workers, persistent_workers=num_workers > 0)


def batches_of(ds: Dataset, batch_size: int, shuffle: bool, seed: int, num_workers: int = 0) -> DataLoader:
    """A DataLoader over a dataset indexed by a list of positions (one item = one whole batch), in seeded
    random or sequential order."""
    order = RandomSampler(ds, generator=torch.Generator().manual_seed(seed)) if shuffle else SequentialSampler(ds)
    return _batched(ds, order, batch_size, num_workers)


def balanced_weights(codes: np.ndarray) -> np.ndarray:
    """Sampling weights that draw every class of ``codes`` (int labels; -1: no label) equally often, the
    unlabelled windows counting as one more class: weight = 1 / (size of the window's class)."""
    codes = np.asarray(codes, dtype=np.int64)
    _, inverse, counts = np.unique(codes, return_inverse=True, return_counts=True)
    return 1.0 / counts[inverse]


def balanced_loader(windows: WindowSet, indices: np.ndarray, codes: np.ndarray, batch_size: int, seed: int,
                    num_workers: int = 0) -> DataLoader:
    """Training batches drawn with replacement so that each class of ``codes`` (one per window of ``indices``)
    is drawn about equally often; an epoch draws ``len(indices)`` windows."""
    ds = WindowBatches(windows, indices)
    order = WeightedRandomSampler(torch.from_numpy(balanced_weights(codes)), num_samples=len(ds), replacement=True,
                                  generator=torch.Generator().manual_seed(seed))
    return _batched(ds, order, batch_size, num_workers)


def batch_loader(windows: WindowSet, indices: np.ndarray, batch_size: int, shuffle: bool, seed: int,
                 num_workers: int = 0) -> DataLoader:
    """A DataLoader that asks the window set for whole batches (vectorised window building)."""
    return batches_of(WindowBatches(windows, indices), batch_size, shuffle, seed, num_workers)


class WindowDataModule(L.LightningDataModule):
    """Train/val/test loaders over one :class:`WindowSet` and one :class:`Split`."""

    def __init__(self, windows: WindowSet, split: Split, batch_size: int, seed: int, num_workers: int = 0,
                 balance: str | None = None):
        super().__init__()
        self.windows = windows
        self.split = split
        self.batch_size = batch_size
        self.seed = seed
        self.num_workers = num_workers
        self.balance = balance  # a classification task: training windows drawn balanced over its classes

    def indices(self, part: str) -> np.ndarray:
        return self.windows.windows_of(self.split.part(part))

    def _loader(self, part: str, shuffle: bool) -> DataLoader:
        return batch_loader(self.windows, self.indices(part), self.batch_size, shuffle, self.seed, self.num_workers)

    def train_dataloader(self) -> DataLoader:
        if self.balance is None:
            return self._loader("train", True)
        idx = self.indices("train")
        return balanced_loader(self.windows, idx, self.windows.class_codes(self.balance, idx), self.batch_size,
                               self.seed, self.num_workers)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", False)
