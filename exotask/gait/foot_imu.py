"""Foot-off (FLP) and foot-strike (FSP) from a foot-mounted IMU, for any mounting orientation, 50–100 Hz.

A stillness detector alone finds *foot-flat*, whose edges come a few hundred ms after foot-strike and before
foot-off, so it is used here only to find stance periods and the direction of the swing. Events are timed on
the sagittal angular rate, following the gyroscope-based methods of Rampp et al. (2014, "Inertial
sensor-based stride parameter calculation from gait sequences in geriatric patients", IEEE TBME) and its
variants (Herzer's), with the SHOE stillness test of Skog et al. (2010, "Zero-velocity detection — an
algorithm evaluation", IEEE TBME):

0. the gyroscope's bias (its median over the recording, dominated by stance) is removed;
1. sagittal axis = first principal component of the angular rate while the foot moves; its sign is fixed
   so that the middle of every swing (the middle of each non-still stretch) is positive;
2. mid-swing = the prominent positive peaks of the (zero-phase low-passed) sagittal rate;
3. foot-off: before each mid-swing peak the push-off trough (the minimum of the sagittal rate); foot-off is
   where the rate has recovered to ``fo_fraction`` of that trough (interpolated between samples);
4. foot-strike: after the mid-swing peak the rate falls through zero into the loading trough; foot-strike is
   where it crosses ``fs_fraction`` of that trough on the way down. The last step of a walk often lands flat
   with no trough; there foot-strike is where the rate has fallen to ``fs_end_fraction`` of the peak;
5. toe-first landings (stair descent): the toes land first and the heel then lowers onto the step, so the
   rate shows two prominent positive peaks, the swing and the heel's drop, with a dip between them where the
   foot stops at contact. When two such peaks (prominence ≥ ``toe_prominence``, height ≥ ``toe_peak_fraction``
   × the mid-swing peak, at most ``toe_gap_s`` apart) lie between the push-off trough and the loading trough,
   and the rate between them falls to ``toe_dip_fraction`` of the lower peak or below, foot-strike is at that
   dip. A swing may have two humps before the heel's drop (three peaks): of the neighbouring pairs, the one
   whose dip falls deepest against its lower peak is the landing (taking the first pair, the swing's notch, put
   some of HuGaDB's descent landings at foot-flat, a labelled stance of 0.40–0.42). Without this rule, on the
   stair descents of HuGaDB, foot-strike landed either at the dip or at the end of the heel's drop (foot-flat),
   about 150 ms later, from one cycle to the next: the stance fraction was
   bimodal (0.42–0.48 and 0.62–0.68); with it, one mode at 0.62–0.69 (docs/data-hugadb.md). A swing with a
   shallow notch (the dip well above zero) is not a landing and keeps rule 4.

6. walk edges (``edge_fraction`` > 0): the first and the last step of a bout of walking (gait initiation and
   termination, shuffles at the end) are smaller than the rest. With the recording's own stride statistics, the
   median mid-swing peak H and median stride T of the steps found by rule 2, a peak down to ``edge_fraction`` × H
   (and as prominent) is taken as a step when it lies 0.5–1.6 T before a bout's first step or after its last (a
   bout: steps less than 1.6 T apart), the nearest one on each side. Thresholds relative to the walk adapt to a
   slow or shuffling walker, where the fixed ones of rule 2 sit at the edge of the tuning people's range.

7. pivot steps (``pivot_fraction`` > 0): a movement between two still stances with no mid-swing peak, whose
   angular rate (all axes: the foot turns rather than swings, beside a U-turn or at a walk's end) reaches
   ``pivot_fraction`` × the recording's median swing peak, is a step. A turning foot does not roll over its toes
   into a swing, so foot-off and foot-strike are where the movement's angular rate rises to half its maximum and
   falls back from it. Measured on the annotated walks it finds most of the turning steps the fixed rules miss and
   adds false events beside the U-turn; it is off by default (docs/data-hugadb.md).

Mid-swing peaks down to ``min_peak`` (1 rad/s) count, so the short first and last steps of a walk (gait
initiation and termination, 1.3–1.5 rad/s) are found; a foot-off also needs a push-off trough before the peak,
so shuffles while standing rarely make one (measured in docs/data-hugadb.md).

The fractions were chosen on the hand-annotated walks of ``shared/data/gait-events`` (subjects 1–9); the
accuracy reached there is measured by ``bench/bench_gait_events.py`` (docs/data-hugadb.md). All durations
scale with the sampling rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.ndimage import uniform_filter1d
from scipy.signal import butter, filtfilt, find_peaks

from ..recordings.recording import GRAVITY


class FootEventSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    still_gyro: float = Field(default=0.6, gt=0, description="rad/s: below this (and acc ≈ 1 g) the foot is still")
    still_acc: float = Field(default=1.5, gt=0, description="m/s²: |‖acc‖ − g| below this counts as still")
    still_s: float = Field(default=0.08, gt=0, description="stillness must last this long")
    lowpass_hz: float = Field(default=10.0, gt=0, description="zero-phase low-pass of the sagittal rate")
    peak_fraction: float = Field(default=0.2, gt=0, lt=1, description="mid-swing peaks above this × the 99th percentile")
    min_peak: float = Field(default=1.0, ge=0, description="rad/s: mid-swing peaks are at least this (walking: 4-8)")
    min_stride_s: float = Field(default=0.5, gt=0, description="mid-swing peaks at least this far apart")
    search_s: float = Field(default=0.5, gt=0, description="how far from mid-swing to look for the troughs")
    fo_fraction: float = Field(default=0.7, gt=0, lt=1, description="foot-off: where the rate has recovered to this × the push-off trough")
    fs_fraction: float = Field(default=0.7, gt=0, lt=1, description="foot-strike: where the rate crosses this × the loading trough")
    fs_min_trough: float = Field(default=0.5, ge=0, description="rad/s: a shallower loading trough means a flat landing")
    fs_end_fraction: float = Field(default=0.1, gt=0, lt=1, description="flat landing: foot-strike at this × the peak")
    toe_prominence: float = Field(default=1.0, ge=0, description="rad/s: toe-first landing, the prominence of the"
                                  " swing's and the heel drop's peaks (0: rule off)")
    toe_peak_fraction: float = Field(default=0.3, gt=0, le=1, description="toe-first landing: both peaks at least"
                                     " this × the mid-swing peak")
    toe_dip_fraction: float = Field(default=0.1, lt=1, description="toe-first landing: the dip between the peaks at"
                                    " most this × the lower peak (the foot stops at contact)")
    toe_gap_s: float = Field(default=0.4, gt=0, description="toe-first landing: the two peaks at most this far apart")
    edge_fraction: float = Field(default=0.0, ge=0, lt=1, description="walk edges: the first and last step of a"
                                 " bout of walking may have a mid-swing peak down to this × the recording's median"
                                 " swing peak, one stride (its median) from the bout (0: rule off)")
    pivot_fraction: float = Field(default=0.0, ge=0, lt=1, description="pivot steps: a movement between two still"
                                  " stances with no swing peak, whose angular rate (all axes) reaches this × the"
                                  " recording's median swing peak, is a step timed at the half maximum of that rate (0: rule off)")


@dataclass(frozen=True)
class FootEvents:
    """Event times in (fractional) samples, and the evidence they were found on: the sagittal rate (raw and
    low-passed), its axis, the mid-swing peak floor of rule 2, the stillness of every sample and the total angular
    rate (every axis, the gyroscope's bias removed)."""

    foot_off: np.ndarray
    foot_strike: np.ndarray
    sagittal: np.ndarray
    axis: np.ndarray
    lowpassed: np.ndarray | None = None
    peak_floor: float | None = None
    still: np.ndarray | None = None
    total_rate: np.ndarray | None = None

    def indices(self) -> tuple[np.ndarray, np.ndarray]:
        """Events as sample indices (rounded): FLP, FSP."""
        return np.round(self.foot_off).astype(np.int64), np.round(self.foot_strike).astype(np.int64)


def stillness(acc: np.ndarray, gyro: np.ndarray, rate: float, s: FootEventSettings) -> np.ndarray:
    """SHOE-style stillness: low angular rate and an acceleration norm near 1 g, held for ``still_s``."""
    raw = (np.linalg.norm(gyro, axis=1) < s.still_gyro) & (np.abs(np.linalg.norm(acc, axis=1) - GRAVITY) < s.still_acc)
    width = max(int(round(s.still_s * rate)), 1)
    return uniform_filter1d(raw.astype(float), width, mode="nearest") > 0.99


def _stillness_edges(still: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the foot starts to move (a still run ends) and where it comes to rest (one begins): sample indices."""
    d = np.diff(still.astype(np.int8))
    return np.flatnonzero(d == -1) + 1, np.flatnonzero(d == 1) + 1


def _movements(starts: np.ndarray, stops: np.ndarray) -> list[tuple[int, int]]:
    """Each movement as (its start, the start of the stillness after it); one that runs to the end is left out."""
    after = np.searchsorted(stops, starts, side="right")
    return [(int(a), int(stops[k])) for a, k in zip(starts, after) if k < stops.size]


def _median_stride(peaks: np.ndarray, rate: float) -> float | None:
    """The recording's median stride (s) between its mid-swing peaks, pauses (gaps of 2.5 s or more) left out;
    None with fewer than two strides."""
    gaps = np.diff(peaks) / rate
    strides = gaps[gaps < 2.5]
    return float(np.median(strides)) if strides.size >= 2 else None


def sagittal_rate(acc: np.ndarray, gyro: np.ndarray, rate: float, s: FootEventSettings,
                  still: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The angular rate about the foot's medio-lateral axis, signed so that mid-swing is positive. ``still``: the
    recording's :func:`stillness`, when the caller has it already."""
    moving = np.linalg.norm(gyro, axis=1) > 1.0
    g = gyro[moving] if moving.sum() >= 10 else gyro
    _, _, vt = np.linalg.svd(g - g.mean(axis=0), full_matrices=False)
    axis = vt[0]
    w = gyro @ axis
    still = stillness(acc, gyro, rate, s) if still is None else still
    votes = []
    for a, b in _movements(*_stillness_edges(still)):
        if 0.2 * rate <= b - a <= 2.5 * rate:
            votes.append(w[a + int(0.3 * (b - a)) : a + int(0.7 * (b - a)) + 1].mean())
    if votes and np.median(votes) < 0:
        w, axis = -w, -axis
    elif not votes and abs(np.percentile(w, 1)) > abs(np.percentile(w, 99)):
        w, axis = -w, -axis
    return w, axis


def _crossing(x: np.ndarray, start: int, stop: int, level: float, rising: bool) -> float | None:
    """First crossing of ``level`` in ``x[start:stop]`` (rising or falling), linearly interpolated."""
    seg = x[start:stop]
    if seg.size < 2:
        return None
    hit = np.flatnonzero(seg[1:] >= level) if rising else np.flatnonzero(seg[1:] <= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    a, b = seg[k], seg[k + 1]
    return start + k + ((level - a) / (b - a) if b != a else 0.0)


def _foot_strike(wf: np.ndarray, p: int, reach: int, rate: float, s: FootEventSettings) -> float | None:
    """Foot-strike after the mid-swing peak at ``p``.

    A normal step falls through zero into the loading trough (heel contact rolls the foot forward): foot-strike
    is where the rate crosses ``fs_fraction`` of that trough. The last step of a walk often lands flat and stops,
    with no trough (shallower than ``fs_min_trough``): there foot-strike is where the rate has fallen to
    ``fs_end_fraction`` of the peak.
    """
    stop = min(p + reach, wf.size)
    z = _crossing(wf, p, stop, 0.0, rising=False)
    if z is not None:
        k = int(np.ceil(z))
        end = min(k + max(int(round(0.15 * rate)), 2), wf.size)
        if end - k >= 1:
            m = k + int(np.argmin(wf[k:end]))
            if wf[m] < -s.fs_min_trough:
                return _crossing(wf, p, m + 1, s.fs_fraction * wf[m], rising=False)
    return _crossing(wf, p, stop, s.fs_end_fraction * wf[p], rising=False)


def _toe_landing(wf: np.ndarray, p: int, reach: int, rate: float, s: FootEventSettings) -> float | None:
    """Foot-strike of a toe-first landing around the mid-swing peak at ``p`` (rule 5 above), or None.

    The peaks are searched from the push-off trough before ``p`` to the loading trough after it (the rate's
    first fall below ``-fs_min_trough``), so ``p`` may be either the swing's peak or the heel drop's."""
    if s.toe_prominence <= 0:
        return None
    lo = max(p - reach, 0)
    start = lo + int(np.argmin(wf[lo:p])) if p - lo >= 2 else lo
    stop = min(p + reach, wf.size)
    below = np.flatnonzero(wf[p:stop] < -s.fs_min_trough)
    end = p + int(below[0]) if below.size else stop
    if end - start < 3:
        return None
    found, _ = find_peaks(wf[start:end], height=max(s.toe_peak_fraction * wf[p], s.min_peak), prominence=s.toe_prominence)
    if found.size < 2:
        return None
    # the swing may have two humps before the heel's drop: of the neighbouring peaks, the pair whose dip falls
    # deepest (against the lower of the two) is the landing
    best, depth = None, np.inf
    for a, b in zip(start + found[:-1], start + found[1:]):
        dip = a + int(np.argmin(wf[a : b + 1]))
        ratio = wf[dip] / min(wf[a], wf[b])
        if b - a <= s.toe_gap_s * rate and ratio <= s.toe_dip_fraction and ratio < depth:
            best, depth = dip, ratio
    return None if best is None else float(best)


def _with_edge_steps(wf: np.ndarray, peaks: np.ndarray, rate: float, s: FootEventSettings) -> np.ndarray:
    """``peaks`` with the first and last step of every bout of walking added where rule 6 finds them."""
    if peaks.size < 3:
        return peaks
    stride = _median_stride(peaks, rate)
    if stride is None:
        return peaks
    gaps = np.diff(peaks) / rate
    big = float(np.median(wf[peaks]))
    low = s.edge_fraction * big
    cand, _ = find_peaks(wf, height=low, prominence=low, distance=max(int(0.4 * stride * rate), 1))
    cand = np.setdiff1d(cand, peaks)
    if cand.size == 0:
        return peaks
    breaks = np.flatnonzero(gaps > 1.6 * stride)
    firsts = peaks[np.concatenate(([0], breaks + 1))]
    lasts = peaks[np.concatenate((breaks, [peaks.size - 1]))]
    lo, hi = 0.5 * stride * rate, 1.6 * stride * rate
    added = []
    for edge, sign in [(x, -1) for x in firsts] + [(x, 1) for x in lasts]:
        d = (cand - edge) * sign
        ok = (d >= lo) & (d <= hi)
        if ok.any():
            added.append(int(cand[ok][np.argmin(d[ok])]))
    return np.unique(np.concatenate([peaks, np.array(added, dtype=peaks.dtype)]))


def half_maximum_crossings(x: np.ndarray, a: int, b: int) -> tuple[float, float]:
    """Where ``x[a:b]`` first rises to half its maximum and last falls from it (interpolated between samples)."""
    seg = x[a:b]
    half = 0.5 * float(seg.max())
    above = np.flatnonzero(seg >= half)
    i, j = int(above[0]), int(above[-1])
    # the sample before the first one above half (and after the last) is below it: the slopes are not flat
    rise = i - (seg[i] - half) / (seg[i] - seg[i - 1]) if i > 0 else float(i)
    fall = j + (seg[j] - half) / (seg[j] - seg[j + 1]) if j + 1 < seg.size else float(j)
    return a + rise, a + fall


def _pivot_steps(norm: np.ndarray, still: np.ndarray, wf: np.ndarray, peaks: np.ndarray, fo: list[float],
                 fs: list[float], rate: float, s: FootEventSettings) -> tuple[list[float], list[float]]:
    """Rule 7: steps the foot turns through rather than swings (a pivot, a shuffle at a walk's end).

    Between two still stances, a movement with no mid-swing peak whose angular rate ``norm`` (every axis) reaches
    ``pivot_fraction`` × the recording's median swing peak is a step. A turning foot does not roll over its toes
    into a swing, so its foot-off and foot-strike are where the movement's angular rate rises to half its
    maximum and falls back from it (the turn's full width at half maximum)."""
    if peaks.size < 3:
        return [], []
    starts, stops = _stillness_edges(still)  # movement starts / stillness starts
    if starts.size == 0 or stops.size == 0:
        return [], []
    fo_a, fs_a = np.array(fo), np.array(fs)
    level = s.pivot_fraction * float(np.median(wf[peaks]))
    stride = _median_stride(peaks, rate) or 1.0
    new_fo, new_fs = [], []
    for a, b in _movements(starts, stops):
        if not 0.2 * stride * rate <= b - a <= 1.2 * stride * rate:
            continue
        if ((peaks >= a) & (peaks < b)).any() or norm[a:b].max() < level:
            continue
        if ((fo_a >= a) & (fo_a < b)).any() or ((fs_a >= a) & (fs_a < b)).any():
            continue  # a step already found there
        off, strike = half_maximum_crossings(norm, a, b)
        if off < strike:
            new_fo.append(off)
            new_fs.append(strike)
    return new_fo, new_fs


def detect(acc: np.ndarray, gyro: np.ndarray, rate: float, settings: FootEventSettings | None = None) -> FootEvents:
    """Foot-off and foot-strike times of a foot IMU (acc m/s², gyro rad/s, any orientation)."""
    s = settings or FootEventSettings()
    acc, gyro = np.asarray(acc, dtype=np.float64), np.asarray(gyro, dtype=np.float64)
    # gyroscope bias: the median rate of a walk is dominated by the still stance phases
    gyro = gyro - np.median(gyro, axis=0) if gyro.shape[0] else gyro
    total = np.linalg.norm(gyro, axis=1)
    still = stillness(acc, gyro, rate, s)
    w, axis = sagittal_rate(acc, gyro, rate, s, still)
    fc = min(s.lowpass_hz, 0.45 * rate)
    b, a = butter(2, fc / (rate / 2))
    wf = filtfilt(b, a, w) if w.size > 12 else w
    top = np.percentile(wf, 99) if wf.size else 0.0
    floor = max(s.peak_fraction * top, s.min_peak)
    peaks, _ = find_peaks(wf, height=floor, distance=max(int(s.min_stride_s * rate), 1), prominence=s.peak_fraction * top)
    if s.edge_fraction > 0:
        peaks = _with_edge_steps(wf, peaks, rate, s)
    reach = max(int(round(s.search_s * rate)), 2)
    fo, fs = [], []
    for p in peaks:
        lo = max(p - reach, 0)
        if p - lo >= 2:
            t = lo + int(np.argmin(w[lo:p]))
            if w[t] < 0:
                x = _crossing(w, t, p + 1, s.fo_fraction * w[t], rising=True)
                if x is not None:
                    fo.append(x)
        x = _toe_landing(wf, p, reach, rate, s)
        if x is None:
            x = _foot_strike(wf, p, reach, rate, s)
        if x is not None:
            fs.append(x)
    if s.pivot_fraction > 0:
        extra_fo, extra_fs = _pivot_steps(total, still, wf, peaks, fo, fs, rate, s)
        fo, fs = sorted(fo + extra_fo), sorted(fs + extra_fs)
    return FootEvents(np.array(fo), np.array(fs), w, axis, wf, float(floor), still, total)


def contact_from_events(n: int, foot_off: np.ndarray, foot_strike: np.ndarray) -> np.ndarray:
    """0/1 contact: on the ground from each foot-strike to the next foot-off (unknown edges: off)."""
    contact = np.zeros(n, dtype=bool)
    fo = np.sort(np.asarray(foot_off, dtype=np.int64))
    for s in np.sort(np.asarray(foot_strike, dtype=np.int64)):
        nxt = fo[fo > s]
        if nxt.size:
            contact[max(s, 0) : min(nxt[0], n)] = True
    return contact
