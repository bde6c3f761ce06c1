"""The plugin contracts: what a task plugin (:mod:`.task`) and a dataset reader (:mod:`.reader`) declare, and
how plugins are found in package metadata (:mod:`.registry`). Plugin authors import these through
:mod:`exotask.api`."""
