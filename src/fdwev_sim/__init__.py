"""fdwev_sim."""
