"""The loaders: a seeded epoch order that a resumed fit replays, shards of data-parallel processes, balanced draws."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DistributedSampler, RandomSampler

from exotask.data.loaders import EpochSampler, ShardSampler, balanced_weights, epoch_order


def test_one_process_draws_exactly_what_a_seeded_random_sampler_draws_epoch_after_epoch():
    data = list(range(50))
    plain = RandomSampler(data, generator=torch.Generator().manual_seed(7))
    ours = EpochSampler(lambda g: RandomSampler(data, generator=g), 7)
    for epoch in range(3):
        ours.set_epoch(epoch)  # what Lightning calls before every epoch
        assert list(ours) == list(plain)


def test_a_resumed_epoch_sampler_replays_the_order_of_the_epoch_it_resumes_at():
    data = list(range(40))
    straight = EpochSampler(lambda g: RandomSampler(data, generator=g), 3)
    orders = [list(straight) for _ in range(4)]
    resumed = EpochSampler(lambda g: RandomSampler(data, generator=g), 3)
    resumed.set_epoch(2)  # a fit resumed after two finished epochs
    assert list(resumed) == orders[2]
    resumed.set_epoch(3)
    assert list(resumed) == orders[3]


@pytest.mark.parametrize("n", [10, 11])
def test_processes_share_the_windows(n):
    data = list(range(n))
    train = [list(epoch_order(data, True, 0, rank, 2)) for rank in (0, 1)]
    assert all(isinstance(epoch_order(data, True, 0, r, 2), DistributedSampler) for r in (0, 1))
    assert len(train[0]) == len(train[1])  # the same number of steps on every process (DDP needs it)
    assert set(train[0]) | set(train[1]) == set(data)
    evaluation = [list(epoch_order(data, False, 0, rank, 2)) for rank in (0, 1)]
    assert sorted(evaluation[0] + evaluation[1]) == data  # every window scored exactly once, no padding
    assert isinstance(epoch_order(data, False, 0, 1, 2), ShardSampler)


def test_balanced_weights_draw_each_class_equally():
    codes = np.array([0] * 90 + [1] * 9 + [2] * 1 + [-1] * 20)
    w = balanced_weights(codes)
    per_class = {c: w[codes == c].sum() for c in (-1, 0, 1, 2)}
    assert all(v == pytest.approx(1.0) for v in per_class.values())
    drawn = codes[torch.multinomial(torch.from_numpy(w), 40000, replacement=True,
                                    generator=torch.Generator().manual_seed(0)).numpy()]
    share = np.array([(drawn == c).mean() for c in (-1, 0, 1, 2)])
    assert np.allclose(share, 0.25, atol=0.02)
