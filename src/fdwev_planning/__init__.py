"""fdwev_planning."""
