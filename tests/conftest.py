"""Test-suite settings shared by every test module."""

import os

from hypothesis import settings

# CI runs the property tests derandomised, so that a run is repeatable; locally they explore new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
