"""A deep peer for exotask's gait-phase model: a causal temporal convolutional network (TCN) in the literature's own
form, trained with Lightning on the same people, recordings, labels and sensor-rotation augmentation as an exotask
gait-phase fit, and scored on the same samples.

The network is the generic TCN of Bai, Kolter and Koltun (2018, "An empirical evaluation of generic convolutional
and recurrent networks for sequence modeling"), the form of the gait-phase and joint-moment TCNs of Molinaro, Kang
et al.: residual blocks of two dilated **causal** 1-D convolutions (left padding only, ReLU, dropout), the dilation
doubling per block, a 1×1 convolution where the width changes, and a per-step linear read-out to (cos, sin) of the
phase (exotask's gait-phase target and squared-error loss). As those TCNs do, it reads the IMU stream at the
sensor's rate, each channel standardised by the training people's mean and standard deviation (not exotask's
resampled, min–max-scaled window), and its receptive field is its window: kernel 4, dilations 1, 2, 4, 8 give 91
samples, 1.55 s at HuGaDB's 58.8 Hz, within exotask's 1.5–1.7 s training windows. Being causal, run over a whole
recording it gives at every sample what it would give streamed sample by sample; it trains sequence to sequence
on random chunks of the training recordings (every step after the first receptive field is a training example),
which is how such networks are trained and what makes it affordable on a CPU. It is a benchmark peer, not part
of exotask (exotask has no backbone plugin API).

Used by ``bench/bench_peers.py``; on its own, ``python bench/peer_tcn.py`` trains one on synthetic walks and
prints its RMSE on a person it never saw and that streaming a prefix gives the same outputs (a smoke run).
"""

from __future__ import annotations

from dataclasses import dataclass

import lightning as L
import numpy as np
import torch
from report import phase_error  # bench/report.py: this module sits beside it (bench_peers.py imports both)
from torch import nn

from exotask.data.augment import AugmentSettings, augment_windows
from exotask.data.pipeline import clean_ends


@dataclass(frozen=True)
class TCNSettings:
    """The TCN's size and training."""

    channels: int = 32
    kernel: int = 4
    levels: int = 4
    dropout: float = 0.1
    chunk: int = 512          # samples per training sequence
    batch_size: int = 32      # sequences per step
    epochs: int = 60          # passes over the training samples (each with new chunk starts)
    lr: float = 1e-3


class CausalConv(nn.Conv1d):
    """A 1-D convolution that sees only the present and the past: padded on the left by (kernel − 1) · dilation."""

    def __init__(self, cin: int, cout: int, kernel: int, dilation: int):
        super().__init__(cin, cout, kernel, dilation=dilation)
        self.left = (kernel - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(nn.functional.pad(x, (self.left, 0)))


class TemporalBlock(nn.Module):
    def __init__(self, cin: int, cout: int, kernel: int, dilation: int, dropout: float):
        super().__init__()
        self.net = nn.Sequential(
            CausalConv(cin, cout, kernel, dilation), nn.ReLU(), nn.Dropout(dropout),
            CausalConv(cout, cout, kernel, dilation), nn.ReLU(), nn.Dropout(dropout),
        )
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.net(x) + self.skip(x))


class CausalTCN(nn.Module):
    """(B, C, T) standardised IMU → (B, 2, T): (cos, sin) of the phase at every step, from that step and the
    ``receptive_field − 1`` before it."""

    def __init__(self, in_channels: int, s: TCNSettings):
        super().__init__()
        blocks, cin = [], in_channels
        for level in range(s.levels):
            blocks.append(TemporalBlock(cin, s.channels, s.kernel, 2 ** level, s.dropout))
            cin = s.channels
        self.blocks = nn.Sequential(*blocks)
        self.out = nn.Conv1d(s.channels, 2, 1)
        self.register_buffer("mean", torch.zeros(in_channels))
        self.register_buffer("std", torch.ones(in_channels))

    @property
    def receptive_field(self) -> int:
        return 1 + sum(2 * b.net[0].left for b in self.blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean[:, None]) / self.std[:, None]
        return self.out(self.blocks(x))


class TCNModule(L.LightningModule):
    def __init__(self, net: CausalTCN, s: TCNSettings, steps: int):
        super().__init__()
        self.net, self.s, self.steps = net, s, steps

    def training_step(self, batch, _):
        valid = batch["valid"]
        err = ((self.net(batch["x"]) - batch["target"]) ** 2).mean(dim=1)
        loss = (err * valid).sum() / valid.sum().clamp(min=1)
        self.log("train_loss", loss, prog_bar=True, batch_size=valid.shape[0])
        return loss

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.s.lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(self.steps, 1))
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}


class _Chunks(torch.utils.data.Dataset):
    """One item per batch of random chunks of the training recordings (new starts and rotations every epoch)."""

    def __init__(self, recordings, targets, valid, s: TCNSettings, augment: AugmentSettings, seed: int, rf: int):
        self.signals = [r.imu.astype(np.float32) for r in recordings]
        self.targets, self.valid, self.s, self.augment, self.seed, self.rf = targets, valid, s, augment, seed, rf
        self.lengths = np.array([x.shape[0] for x in self.signals])
        usable = int(np.maximum(self.lengths - rf, 0).sum())  # steps that have a whole receptive field
        self.per_epoch = max(1, int(np.ceil(usable / (s.chunk - rf + 1) / s.batch_size)))
        self.epoch = 0

    def __len__(self) -> int:
        return self.per_epoch

    def __getitem__(self, i: int) -> dict:
        s = self.s
        rng = np.random.default_rng((self.seed, self.epoch, i))
        p = np.maximum(self.lengths - s.chunk, 0).astype(float) + 1
        recs = rng.choice(len(self.signals), size=s.batch_size, p=p / p.sum())
        x = np.zeros((s.batch_size, s.chunk, 6), np.float32)
        tgt = np.zeros((s.batch_size, 2, s.chunk), np.float32)
        ok = np.zeros((s.batch_size, s.chunk), np.float32)
        for b, r in enumerate(recs):
            n = min(s.chunk, self.lengths[r])
            a = int(rng.integers(0, self.lengths[r] - n + 1))
            x[b, :n] = self.signals[r][a:a + n]
            tgt[b, :, :n] = self.targets[r][a:a + n].T
            ok[b, :n] = self.valid[r][a:a + n]
        ok[:, : self.rf - 1] = 0  # a step without its whole receptive field is not trained on
        if self.augment.active:
            x = augment_windows(x, self.augment, rng)
        return {"x": torch.from_numpy(np.ascontiguousarray(x.transpose(0, 2, 1))), "target": torch.from_numpy(tgt),
                "valid": torch.from_numpy(ok)}


class _NextEpoch(L.Callback):
    def __init__(self, chunks: _Chunks):
        self.chunks = chunks

    def on_train_epoch_start(self, trainer, pl_module):
        self.chunks.epoch = trainer.current_epoch


def input_valid(rec, rf: int) -> np.ndarray:
    """Per sample: the receptive field ending there is whole and touches no faulty input sample."""
    ends = np.arange(rec.n_samples)
    return (ends >= rf - 1) & clean_ends(rec.input_valid, ends, rf)


def train_tcn(recordings, phases, augment: AugmentSettings, seed: int, s: TCNSettings = TCNSettings()) -> CausalTCN:
    """A TCN trained on ``recordings`` with their phase labels ``phases`` (``(n,)`` %, NaN where unlabelled);
    returns the network in eval mode."""
    L.seed_everything(seed, workers=True, verbose=False)
    net = CausalTCN(6, s)
    rf = net.receptive_field
    signal = np.concatenate([r.imu[r.input_valid] if r.input_valid is not None else r.imu for r in recordings])
    net.mean.copy_(torch.from_numpy(signal.mean(axis=0)).float())
    net.std.copy_(torch.from_numpy(signal.std(axis=0) + 1e-6).float())
    targets, valid = [], []
    for rec, ph in zip(recordings, phases):
        theta = np.radians(np.nan_to_num(ph) * 3.6)
        targets.append(np.stack([np.cos(theta), np.sin(theta)], axis=1).astype(np.float32))
        valid.append(np.isfinite(ph) & input_valid(rec, rf))
    chunks = _Chunks(recordings, targets, valid, s, augment, seed, rf)
    loader = torch.utils.data.DataLoader(chunks, batch_size=None, shuffle=False, num_workers=0)
    module = TCNModule(net, s, steps=len(chunks) * s.epochs)
    trainer = L.Trainer(max_epochs=s.epochs, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_model_summary=False, callbacks=[_NextEpoch(chunks)], deterministic=True,
                        enable_progress_bar=True)
    trainer.fit(module, loader)
    return net.eval()


def predict_tcn(net: CausalTCN, rec) -> np.ndarray:
    """The TCN's phase (%) at every sample of ``rec`` whose receptive field is whole and free of faulty input
    (NaN elsewhere)."""
    with torch.no_grad():
        v = net(torch.from_numpy(np.ascontiguousarray(rec.imu.T, dtype=np.float32))[None])[0].numpy()
    out = np.mod(np.degrees(np.arctan2(v[1], v[0])) / 3.6, 100.0)
    out[~input_valid(rec, net.receptive_field)] = np.nan
    return out


def parameter_count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


if __name__ == "__main__":
    from exotask.api import ContactSettings, Recording, SynthSettings, generate, phase_labels, recording_cycles

    recs = generate(SynthSettings(subjects=4, seconds=30, seed=0))
    phases = []
    for r in recs:
        ph, ok = phase_labels(r.n_samples, recording_cycles(r, ContactSettings()))
        phases.append(np.where(ok, ph, np.nan))
    test = recs[-1].subject
    train = [i for i, r in enumerate(recs) if r.subject != test]
    net = train_tcn([recs[i] for i in train], [phases[i] for i in train], AugmentSettings(), seed=0,
                    s=TCNSettings(epochs=10))
    errs = []
    for r, ph in zip(recs, phases):
        if r.subject == test:
            p = predict_tcn(net, r)
            k = np.isfinite(p) & np.isfinite(ph)
            errs.append(phase_error(p[k], ph[k]))
    e = np.concatenate(errs)
    r = recs[-1]
    head = Recording(rate=r.rate, imu=r.imu[:300], subject="S", recording_id="head")
    same = np.allclose(predict_tcn(net, head), predict_tcn(net, r)[:300], atol=1e-4, equal_nan=True)
    print(f"TCN: {parameter_count(net)} parameters, receptive field {net.receptive_field} samples;"
          f" synthetic unseen-person RMSE {np.sqrt(np.mean(e ** 2)):.2f} %; a prefix gives the same outputs: {same}")
