"""The names of the exported model format, shared by the writer (:mod:`exotask.deploy.export`) and the reader on
the robot (:mod:`exotask.stream`). No torch here: the robot side imports it."""

#: what ``exotask export`` writes: the format name, and the ONNX metadata property holding its JSON description
FORMAT = "exotask-onnx"
METADATA_KEY = "exotask"

#: the prefix of the flat metadata properties: the few facts a C program needs, each one plain string, so that
#: reading them takes onnxruntime's metadata lookup and no JSON parser (examples/c/exotask_stream.c)
FLAT_PREFIX = "exotask."


def flat_metadata(meta: dict) -> dict[str, str]:
    """The facts of an export's metadata that a program in C reads, as plain strings:

    ``exotask.input`` (the input's name), ``exotask.rate_hz``, ``exotask.window_samples``, ``exotask.channels``,
    ``exotask.tasks`` (the decoded outputs' names, space separated, in the metadata's task order),
    ``exotask.classes.<task>`` (a classification task's class names, comma separated, in its output's order) and
    ``exotask.frame`` (18 numbers: the acc then the gyro matrix, row by row, that map a sensor sample into the
    model's frame).
    """
    inp = meta["input"]
    frame = inp["frame"]
    flat = {
        "input": inp["name"],
        "rate_hz": repr(float(inp["rate_hz"])),
        "window_samples": str(int(inp["window_samples"])),
        "channels": str(len(inp["channels"])),
        "tasks": " ".join(spec["outputs"]["decoded"] for spec in meta["tasks"].values()),
        "frame": " ".join(repr(float(v)) for key in ("acc_matrix", "gyro_matrix") for row in frame[key] for v in row),
    }
    for spec in meta["tasks"].values():
        if spec.get("class_names") is not None:
            flat[f"classes.{spec['outputs']['decoded']}"] = ",".join(spec["class_names"])
    return {FLAT_PREFIX + k: v for k, v in flat.items()}


#: what ``exotask export --out model.tflite`` writes: the format name, and the flatbuffer's metadata entry holding
#: its JSON description (the same as the ``.json`` beside it)
LITERT_FORMAT = "exotask-litert"
LITERT_METADATA = "exotask"
