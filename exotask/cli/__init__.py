"""The ``exotask`` command line (typer): one module per command group, all through one override path.

- :mod:`.app`: the typer applications, the consoles, how errors and messages look, :func:`main`;
- :mod:`.overrides`: the config file, ``--set``, ``--option`` and each command's flags, merged in one place;
- :mod:`.render`: tables and report lines;
- the commands: :mod:`.plugins` (``tasks``), :mod:`.data` (``data synth/formats/inspect``), :mod:`.training`
  (``fit``, ``transfer``), :mod:`.evaluation` (``evaluate``, ``predict``), :mod:`.deployment` (``export``,
  ``stream``), :mod:`.experiments` (``experiment data-efficiency/gait-phase``).
"""

from . import data, deployment, evaluation, experiments, plugins, training  # noqa: F401  (they register the commands)
from .app import app, main
from .overrides import pairs as reader_options

__all__ = ["app", "main", "reader_options"]
