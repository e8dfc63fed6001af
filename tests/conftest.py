"""Suite-wide settings.

Hypothesis explores with a fixed seed (``derandomize``): property tests still cover hundreds
of generated cases, but a CI run never turns red on a case no earlier run could have seen.
Set ``HYPOTHESIS_PROFILE=explore`` to search with fresh randomness locally.
"""
import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
