"""Errors that exotask reports to users as one line (the CLI prints them without a traceback)."""


class ExotaskError(Exception):
    """Base class: the message is complete, one line, and names what was wrong and what was expected."""


class DataError(ExotaskError):
    """A recording or data folder is missing, malformed or unsuitable."""


class ConfigError(ExotaskError):
    """A configuration file or option is invalid."""


class PluginError(ExotaskError):
    """A task plugin is unknown, broken, duplicated or violates the contract."""


class CheckpointError(ExotaskError):
    """A checkpoint cannot be read or does not fit what was asked of it."""
