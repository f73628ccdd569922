"""Shared fixtures: deterministic seeds for hypothesis and numpy."""
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60)
settings.load_profile("ci")
