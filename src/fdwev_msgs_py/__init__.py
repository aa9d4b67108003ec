"""fdwev_msgs_py."""
