"""``python -m exotask.cli``: the ``exotask`` command."""

from . import main

main()
