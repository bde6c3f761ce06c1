"""The names of the exported model format, shared by the writer (:mod:`exotask.deploy.export`) and the reader on
the robot (:mod:`exotask.stream`). No torch here: the robot side imports it."""

#: what ``exotask export`` writes: the format name, and the ONNX metadata property holding its JSON description
FORMAT = "exotask-onnx"
METADATA_KEY = "exotask"
