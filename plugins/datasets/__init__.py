"""exotask's built-in dataset readers, registered through the ``exotask.datasets`` entry-point group."""
