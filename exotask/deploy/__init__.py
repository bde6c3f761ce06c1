"""Taking a trained model off the training machine: the deployable graph (:mod:`.graph`: the input pipeline,
one backbone pass, every head and its decoding, in torch operations) and its ONNX export with metadata
(:mod:`.export`). Running an exported model needs only :mod:`exotask.stream` (numpy and onnxruntime)."""
