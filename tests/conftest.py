"""Test configuration.

Under CI (the environment variable CI is set) hypothesis runs derandomized, so a
submission's verdict does not depend on which random examples a run draws; local
runs keep exploring new examples (and replay failures from .hypothesis/).
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
