"""Shared pieces: the vehicle-parameter set, the linear lateral model, path geometry."""
