"""The clustering's own warnings, silenced per thread, not through the process-wide warnings filters: a consensus's
members are fitted in joblib's threads and the consensus itself may be fitted in one (as a baseline of another
clustering) while other fits warn, and catch_warnings would silence (or record) every thread's warnings at once.

* :func:`as_member`: a consensus's member leaves the warnings that its consensus gives once for all members
  (short drives, too few sequences to merge) to the consensus;
* :func:`unwarned`: a diagnostic refit (terrain.clustering.true_run_merge_nmi) gives none of them (they would
  tell of a shortfall of the refit, not of the run).

Both hold in the calling thread only: a consensus fitted inside them with ``n_jobs`` > 1 fits its other members
in joblib's threads, which do not inherit them (true_run_merge_nmi refits one member, in its own thread).
"""

from __future__ import annotations

import contextlib
import threading
import warnings
from collections.abc import Iterator

_state = threading.local()
_MEMBER, _UNWARNED = "member", "unwarned"  # the flags of _state


@contextlib.contextmanager
def _flag(name: str) -> Iterator[None]:
    before = getattr(_state, name, False)
    setattr(_state, name, True)
    try:
        yield
    finally:
        setattr(_state, name, before)


def as_member() -> contextlib.AbstractContextManager[None]:
    """Within the block, in this thread only, a fit does not give the warnings its consensus gives once for all
    of its members."""
    return _flag(_MEMBER)


def fitting_as_member() -> bool:
    """Whether this thread is inside :func:`as_member`."""
    return getattr(_state, _MEMBER, False)


def unwarned() -> contextlib.AbstractContextManager[None]:
    """Within the block, in this thread only, the clustering gives none of its own warnings (:func:`warn`)."""
    return _flag(_UNWARNED)


def warn(message: str, stacklevel: int = 2) -> None:
    """``warnings.warn(message, UserWarning, stacklevel)`` (``stacklevel`` counted from the caller of this
    function, as warnings.warn counts it from its own caller), unless this thread is inside :func:`unwarned`."""
    if not getattr(_state, _UNWARNED, False):
        warnings.warn(message, UserWarning, stacklevel=stacklevel + 1)
