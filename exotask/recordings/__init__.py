"""Recordings: the in-memory :class:`~.recording.Recording` every reader produces, the generic CSV format
(:mod:`.csvformat`), lost-sample regridding (:mod:`.gaps`), sensor-fault detection (:mod:`.faults`), the parse
cache (:mod:`.cache`) and the built-in synthetic set (:mod:`.synth`). Imports neither torch nor Lightning."""
