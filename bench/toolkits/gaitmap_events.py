"""Gait events of foot IMUs by gaitmap's methods, for ``bench/bench_event_toolkits.py`` (run in the toolkit's own
environment: ``bench/toolkits/requirements.txt``; it needs numpy, pandas and gaitmap only, not exotask).

    python bench/toolkits/gaitmap_events.py IN.npz OUT.json

``IN.npz``: per foot ``<key>/acc`` (n, 3) m/s², ``<key>/gyro`` (n, 3) rad/s, ``<key>/rate`` and ``<key>/side``
("left"/"right"), sensor frame as recorded. Each foot goes through gaitmap's own pipeline (its "MaD" gait pipeline
example): z to gravity (``align_dataset_to_gravity``), the medio-lateral axis to y by PCA (``PcaAlignment``), the
walking direction to +x (``ForwardDirectionSignAlignment``), foot body frame (``convert_left/right_foot_to_fbf``),
strides by ``BarthDtw``, then each event method on those strides: ``RamppEventDetection`` (Rampp et al. 2014),
``FilteredRamppEventDetection``, ``HerzerEventDetection``. ``OUT.json``: per method and foot, the foot-off (``tc``,
terminal contact) and foot-strike (``ic``, initial contact) samples, any method that failed with its message, and
BarthDtw's strides (start, end samples) per foot.
"""

from __future__ import annotations

import json
import sys
import warnings

import numpy as np
import pandas as pd
from gaitmap.event_detection import FilteredRamppEventDetection, HerzerEventDetection, RamppEventDetection
from gaitmap.preprocessing.sensor_alignment import ForwardDirectionSignAlignment, PcaAlignment, align_dataset_to_gravity
from gaitmap.stride_segmentation import BarthDtw
from gaitmap.utils.coordinate_conversion import convert_left_foot_to_fbf, convert_right_foot_to_fbf

METHODS = {"gaitmap Rampp": RamppEventDetection, "gaitmap FilteredRampp": FilteredRamppEventDetection,
           "gaitmap Herzer": HerzerEventDetection}


def body_frame(acc: np.ndarray, gyro: np.ndarray, rate: float, side: str) -> pd.DataFrame:
    data = pd.DataFrame(np.concatenate([acc, np.degrees(gyro)], axis=1),
                        columns=["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"])
    data = align_dataset_to_gravity(data, rate)
    data = PcaAlignment(target_axis="y", pca_plane_axis=("gyr_x", "gyr_y")).align(data).aligned_data_
    data = ForwardDirectionSignAlignment(forward_direction="x", rotation_axis="z").align(
        data, sampling_rate_hz=rate).aligned_data_
    return (convert_left_foot_to_fbf if side == "left" else convert_right_foot_to_fbf)(data)


def main() -> None:
    src, out = sys.argv[1], sys.argv[2]
    z = np.load(src)
    keys = sorted({k.rsplit("/", 1)[0] for k in z.files})
    result = {m: {} for m in METHODS}
    failed = {m: {} for m in METHODS}
    segmented = {}
    warnings.simplefilter("ignore")
    for key in keys:
        rate, side = float(z[f"{key}/rate"]), str(z[f"{key}/side"])
        try:
            bf = body_frame(z[f"{key}/acc"], z[f"{key}/gyro"], rate, side)
            strides = BarthDtw().segment(data=bf, sampling_rate_hz=rate).stride_list_
            segmented[key] = [[float(a), float(b)] for a, b in zip(strides["start"], strides["end"])]
        except Exception as exc:  # a foot the toolkit cannot segment: every method fails on it, with the reason
            for m in METHODS:
                failed[m][key] = f"segmentation: {type(exc).__name__}: {exc}"
            continue
        for m, cls in METHODS.items():
            try:
                ev = cls().detect(data=bf, stride_list=strides, sampling_rate_hz=rate).annotated_original_event_list_
                result[m][key] = {"foot_off": sorted(set(ev["tc"].dropna().astype(float))),
                                  "foot_strike": sorted(set(ev["ic"].dropna().astype(float)))}
            except Exception as exc:
                failed[m][key] = f"{type(exc).__name__}: {exc}"
    with open(out, "w") as f:
        json.dump({"events": result, "failed": failed, "strides": segmented}, f)


if __name__ == "__main__":
    main()
