"""Lightning/PyTorch loaders over a :class:`~exotask.data.windowset.WindowSet`: each item is a whole batch, so
windows are built vectorised, per batch."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import lightning as L
import numpy as np
import torch
from torch.utils.data import (
    BatchSampler,
    DataLoader,
    Dataset,
    DistributedSampler,
    RandomSampler,
    Sampler,
    SequentialSampler,
    WeightedRandomSampler,
)

from .augment import AugmentSettings
from .splits import Split
from .windowset import WindowSet


class WindowBatches(Dataset):
    """A map-style dataset whose items are whole batches: it is indexed with a list of positions; ``augment``
    (training only): sensor-frame augmentation, drawn from ``seed`` and each batch's windows."""

    def __init__(self, windows: WindowSet, indices: np.ndarray, augment: AugmentSettings | None = None, seed: int = 0):
        self.windows = windows
        self.indices = np.asarray(indices, dtype=np.int64)
        self.augment = augment  # WindowSet.batch ignores settings that are all off
        self.seed = seed

    def __len__(self) -> int:
        return int(self.indices.size)

    def __getitem__(self, positions) -> dict:
        return self.windows.batch(self.indices[np.asarray(positions, dtype=np.int64)], self.augment, self.seed)


class Batches(BatchSampler):
    """A :class:`BatchSampler` that passes Lightning's per-epoch ``set_epoch`` on to the order it batches."""

    def set_epoch(self, epoch: int) -> None:
        if callable(getattr(self.sampler, "set_epoch", None)):
            self.sampler.set_epoch(epoch)


class EpochSampler(Sampler[int]):
    """A seeded random order whose draws for epoch ``e`` depend only on ``(seed, e)``: ``make(generator)``
    builds the sampler (random, or weighted with replacement) that draws from one ``torch.Generator`` seeded with
    ``seed``, epoch after epoch, exactly as a plain sampler with that generator does; ``set_epoch(e)`` (called by
    Lightning before every epoch) replays the draws of epochs ``0..e-1`` when the sampler has not drawn them itself,
    so a fit resumed at epoch ``e`` sees the order an uninterrupted one would."""

    def __init__(self, make: Callable[[torch.Generator], Sampler[int]], seed: int):
        self.seed = seed
        self._generator = torch.Generator().manual_seed(seed)
        self._inner = make(self._generator)
        self._drawn = 0  # epochs drawn from the generator so far

    def set_epoch(self, epoch: int) -> None:
        if epoch != self._drawn:
            self._generator.manual_seed(self.seed)
            for _ in range(epoch):
                for _ in self._inner:
                    pass
            self._drawn = epoch

    def __iter__(self) -> Iterator[int]:
        self._drawn += 1
        return iter(self._inner)

    def __len__(self) -> int:
        return len(self._inner)


class ShardSampler(Sampler[int]):
    """Positions ``rank, rank + world, ...`` of ``0..n-1`` in order: one process's share of an evaluation set
    under data-parallel training, unpadded (every window is scored once; the metrics are synced by torchmetrics)."""

    def __init__(self, n: int, rank: int, world: int):
        self.n, self.rank, self.world = n, rank, world

    def __iter__(self) -> Iterator[int]:
        return iter(range(self.rank, self.n, self.world))

    def __len__(self) -> int:
        return len(range(self.rank, self.n, self.world))


def _batched(ds: Dataset, order: Sampler, batch_size: int, num_workers: int) -> DataLoader:
    """A DataLoader handing ``ds`` (indexed by a list of positions, one item = one whole batch) the positions
    ``order`` yields, ``batch_size`` at a time."""
    return DataLoader(ds, sampler=Batches(order, batch_size, drop_last=False), batch_size=None,
                      num_workers=num_workers, persistent_workers=num_workers > 0)


def epoch_order(ds: Dataset, shuffle: bool, seed: int, rank: int = 0, world: int = 1) -> Sampler[int]:
    """The positions of ``ds`` one process visits in an epoch. One process: every position, in a seeded random
    (:class:`EpochSampler`) or sequential order. ``world`` processes (data-parallel training): training shuffles
    and shards the Lightning way (a :class:`DistributedSampler`, the same number of batches on every process);
    evaluation shards in order, unpadded (:class:`ShardSampler`)."""
    if world > 1:
        if shuffle:
            return DistributedSampler(ds, num_replicas=world, rank=rank, shuffle=True, seed=seed, drop_last=False)
        return ShardSampler(len(ds), rank, world)
    if shuffle:
        return EpochSampler(lambda g: RandomSampler(ds, generator=g), seed)
    return SequentialSampler(ds)


def batches_of(ds: Dataset, batch_size: int, shuffle: bool, seed: int, num_workers: int = 0, rank: int = 0,
               world: int = 1) -> DataLoader:
    """A DataLoader over a dataset indexed by a list of positions (one item = one whole batch), in seeded
    random or sequential order; with ``world`` > 1, this process's (``rank``'s) share of it."""
    return _batched(ds, epoch_order(ds, shuffle, seed, rank, world), batch_size, num_workers)


def balanced_weights(codes: np.ndarray) -> np.ndarray:
    """Sampling weights that draw every class of ``codes`` (int labels; -1: no label) equally often, the
    unlabelled windows counting as one more class: weight = 1 / (size of the window's class)."""
    codes = np.asarray(codes, dtype=np.int64)
    _, inverse, counts = np.unique(codes, return_inverse=True, return_counts=True)
    return 1.0 / counts[inverse]


def balanced_loader(windows: WindowSet, indices: np.ndarray, codes: np.ndarray, batch_size: int, seed: int,
                    num_workers: int = 0, rank: int = 0, world: int = 1,
                    augment: AugmentSettings | None = None) -> DataLoader:
    """Training batches drawn with replacement so that each class of ``codes`` (one per window of ``indices``)
    is drawn about equally often; an epoch draws ``len(indices)`` windows (each of ``world`` processes a
    ``world``-th of them, from its own seeded stream)."""
    ds = WindowBatches(windows, indices, augment, seed)
    weights = torch.from_numpy(balanced_weights(codes))
    draws = -(-len(ds) // world)
    order = EpochSampler(lambda g: WeightedRandomSampler(weights, num_samples=draws, replacement=True, generator=g),
                         seed if world == 1 else seed + 7919 * rank)
    return _batched(ds, order, batch_size, num_workers)


def batch_loader(windows: WindowSet, indices: np.ndarray, batch_size: int, shuffle: bool, seed: int,
                 num_workers: int = 0, rank: int = 0, world: int = 1,
                 augment: AugmentSettings | None = None) -> DataLoader:
    """A DataLoader that asks the window set for whole batches (vectorised window building); ``augment``:
    sensor-frame augmentation of every batch (for training loaders only)."""
    return batches_of(WindowBatches(windows, indices, augment, seed), batch_size, shuffle, seed, num_workers, rank,
                      world)


class IndexDataModule(L.LightningDataModule):
    """Train/val/test loaders over given windows of one :class:`WindowSet` (``None``: no such loader). The
    loaders are built when Lightning asks for them, so that under data-parallel training each process reads its
    own share (the trainer's rank and world size); ``balance``: class codes of the training windows to draw
    balanced over."""

    def __init__(self, windows: WindowSet, train: np.ndarray | None, val: np.ndarray | None = None,
                 test: np.ndarray | None = None, batch_size: int = 128, seed: int = 0, num_workers: int = 0,
                 balance: np.ndarray | None = None, augment: AugmentSettings | None = None):
        super().__init__()
        self.augment = augment
        self.windows = windows
        self.parts = {"train": train, "val": val, "test": test}
        self.batch_size = batch_size
        self.seed = seed
        self.num_workers = num_workers
        self.balance = balance

    def _where(self) -> tuple[int, int]:
        trainer = getattr(self, "trainer", None)
        return (trainer.global_rank, trainer.world_size) if trainer is not None else (0, 1)

    def _loader(self, part: str, shuffle: bool, augment: AugmentSettings | None = None) -> DataLoader:
        rank, world = self._where()
        return batch_loader(self.windows, self.parts[part], self.batch_size, shuffle, self.seed, self.num_workers,
                            rank, world, augment)

    def train_dataloader(self) -> DataLoader:
        if self.balance is None:
            return self._loader("train", True, self.augment)
        rank, world = self._where()
        return balanced_loader(self.windows, self.parts["train"], self.balance, self.batch_size, self.seed,
                               self.num_workers, rank, world, self.augment)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False) if self.parts["val"] is not None else []

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", False)


class WindowDataModule(IndexDataModule):
    """Train/val/test loaders over one :class:`WindowSet` and one :class:`Split`; ``balance``: a classification
    task whose classes training windows are drawn balanced over."""

    def __init__(self, windows: WindowSet, split: Split, batch_size: int, seed: int, num_workers: int = 0,
                 balance: str | None = None, augment: AugmentSettings | None = None):
        parts = {p: windows.windows_of(split.part(p)) for p in ("train", "val", "test")}
        codes = windows.class_codes(balance, parts["train"]) if balance is not None else None
        super().__init__(windows, parts["train"], parts["val"], parts["test"], batch_size, seed, num_workers, codes,
                         augment)
