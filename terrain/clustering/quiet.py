"""What a consensus's members leave for the consensus to warn of once (short drives, too few sequences to
merge): silenced per thread, not through the process-wide warnings filters, as the members are fitted in joblib's
threads and the consensus itself may be fitted in one (as a baseline of another clustering) while other fits warn.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

_member = threading.local()


@contextlib.contextmanager
def as_member() -> Iterator[None]:
    """Within the block, in this thread only, a fit does not give the warnings its consensus gives once for all
    of its members."""
    before = getattr(_member, "on", False)
    _member.on = True
    try:
        yield
    finally:
        _member.on = before


def fitting_as_member() -> bool:
    """Whether this thread is inside :func:`as_member`."""
    return getattr(_member, "on", False)
