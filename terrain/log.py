"""Rank-aware logging: under DDP a message is written once (by global rank 0), not once per process.

``log = RankedLogger(__name__)`` is used like a ``logging.Logger``. ``rank_zero_only=False`` makes every rank log,
each line prefixed with ``[rank N]``. The rank is Lightning's (``rank_zero_only.rank``: set from the launcher's
environment at import, and by the strategy when a Trainer starts); lightning_utilities does not import torch, so
torch-free packages can use this too.
"""

from __future__ import annotations

import logging
from typing import Any, Mapping

from lightning_utilities.core.rank_zero import rank_zero_only


def current_rank() -> int:
    return int(getattr(rank_zero_only, "rank", 0) or 0)


class RankedLogger(logging.LoggerAdapter):
    def __init__(self, name: str = __name__, rank_zero_only: bool = True, extra: Mapping[str, Any] | None = None):
        super().__init__(logging.getLogger(name), extra or {})
        self.rank_zero_only = rank_zero_only

    def log(self, level: int, msg: object, *args: Any, **kwargs: Any) -> None:
        if not self.isEnabledFor(level):
            return
        rank = current_rank()
        if self.rank_zero_only and rank != 0:
            return
        if not self.rank_zero_only:
            msg = f"[rank {rank}] {msg}"
        msg, kwargs = self.process(msg, kwargs)
        self.logger.log(level, msg, *args, **kwargs)
