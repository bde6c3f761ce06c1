"""exotask: multitask recognition models for lower-limb exoskeletons.

One shared 1-D CNN backbone (Kim et al., Table 1) feeds task heads that are plugins (entry-point group
``exotask.tasks``). Plugin authors import from :mod:`exotask.api`; ``docs/architecture.md`` shows the layers.
Importing ``exotask`` imports neither torch nor numpy.
"""

from importlib.metadata import PackageNotFoundError, version

from . import _compat

try:
    __version__ = version("exotask")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_compat.install()

__all__ = ["__version__"]
