"""fdwev_control."""
