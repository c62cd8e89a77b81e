"""The built-in filter plugins, installed as ``gridmap_plugins`` and registered through the
entry-point group ``gridmap.filters`` exactly as a third-party package would register its own."""
