"""Recorded robot logs: readers of their formats (the registry ``LOG_FORMATS``), a log mapped
into the evidence grid, and the yardstick its map is scored against."""
