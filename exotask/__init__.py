"""exotask: multitask recognition models for lower-limb exoskeletons.

One shared 1-D CNN backbone (Kim et al., Table 1) feeds task heads that are plugins
(entry-point group ``exotask.tasks``). See ``docs/`` for the plugin contract and data format.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("exotask")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
