"""Launcher, recorder, replay, report and introspection tools."""
