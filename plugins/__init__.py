"""exotask's built-in task plugins. Each is registered through the ``exotask.tasks`` entry-point group in
exotask's own package metadata, exactly as a third-party plugin registers itself; the core never imports them."""
