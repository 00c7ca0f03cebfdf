"""The trace counter of the jitted cores (tests assert that new parameter values do not retrace)."""

from __future__ import annotations

import collections

# Counts how often each jitted core is traced (tests assert that new values
# of the robot parameters or of q do not retrace).
TRACES: collections.Counter = collections.Counter()
