"""exotask: multitask recognition models for lower-limb exoskeletons.

One shared 1-D CNN backbone (Kim et al., Table 1) feeds task heads that are plugins (entry-point group
``exotask.tasks``). Plugin authors import from :mod:`exotask.api`; ``docs/architecture.md`` shows the layers.
Importing ``exotask`` imports neither torch nor numpy.

Messages (what a run is doing, and warnings such as an old task's outputs about to change) go through
:mod:`logging`, loggers ``exotask.*``; the ``exotask`` command prints them, a program that uses exotask as a
library shows them with e.g. ``logging.basicConfig(level=logging.INFO)``.
"""

import logging
from importlib.metadata import PackageNotFoundError, version

from . import _compat

try:
    __version__ = version("exotask")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_compat.install()
logging.getLogger(__name__).addHandler(logging.NullHandler())  # the program decides where messages go

__all__ = ["__version__"]
