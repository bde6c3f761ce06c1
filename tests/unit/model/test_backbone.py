"""The backbone of Table 1: block output shapes, one pass up to the deepest block asked for, attach points named with
close matches."""

import pytest
import torch

from exotask.errors import PluginError
from exotask.model.backbone import TABLE1, Backbone, BackboneSpec

# Table 1 of Kim et al.: output (channels × length) of every block for a 6 × 200 input
TABLE1_OUT = {
    "block1": (10, 98), "block2": (20, 47), "block3": (20, 45), "block4": (30, 43), "block5": (30, 41),
    "block6": (40, 39), "block7": (40, 37), "block8": (50, 35), "block9": (50, 33),
}


def test_default_spec_is_table1():
    assert BackboneSpec().blocks == TABLE1
    assert BackboneSpec().shapes() == TABLE1_OUT


@pytest.mark.parametrize("name", sorted(TABLE1_OUT))
def test_every_block_output_shape(name):
    net = Backbone(BackboneSpec()).eval()
    out = net(torch.randn(4, 6, 200), [name])
    assert tuple(out[name].shape) == (4, *TABLE1_OUT[name])


def test_one_pass_stops_at_deepest_requested_block():
    net = Backbone(BackboneSpec()).eval()
    calls = []
    for i, block in enumerate(net.blocks):
        block.register_forward_hook(lambda m, a, o, i=i: calls.append(i))
    out = net(torch.randn(2, 6, 200), ["block2", "block5"])
    assert set(out) == {"block2", "block5"}
    assert calls == [0, 1, 2, 3, 4]  # each block once, nothing past block 5


def test_unknown_attach_block_suggests_close_match():
    net = Backbone(BackboneSpec())
    with pytest.raises(PluginError, match="did you mean block2"):
        net.check_attach("blok2", "task 'terrain'")


def test_spec_that_shrinks_to_nothing_is_rejected():
    with pytest.raises(ValueError, match="block2 would output length"):
        BackboneSpec(in_length=12, blocks=[{"channels": 4, "kernel": 5, "pool": 2}, {"channels": 4, "kernel": 5}]).shapes()
