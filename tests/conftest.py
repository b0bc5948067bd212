"""Shared test configuration: ``tests/`` on ``sys.path`` (for ``oracle``) and hypothesis profiles.

The ``ci`` profile (derandomised, no deadline) is loaded when the ``CI`` environment variable is
set; otherwise ``dev`` (random, no deadline). ``HYPOTHESIS_PROFILE`` (or ``--hypothesis-profile``)
overrides both; ``thorough`` runs 400 examples per test for bug hunting.
"""

import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

try:
    from hypothesis import HealthCheck, settings
except ImportError:  # pragma: no cover - hypothesis is in the test extra
    pass
else:
    _common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("ci", derandomize=True, max_examples=40, print_blob=True, **_common)
    settings.register_profile("dev", max_examples=25, **_common)
    settings.register_profile("thorough", max_examples=400, **_common)  # bug hunting
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE",
                                         "ci" if os.environ.get("CI") else "dev"))
