"""Rank-aware logging: one line per message under DDP."""

from __future__ import annotations

import logging

import pytest
from lightning_utilities.core.rank_zero import rank_zero_only

from terrain.log import RankedLogger


@pytest.fixture
def rank(monkeypatch):
    def set_rank(value: int) -> None:
        monkeypatch.setattr(rank_zero_only, "rank", value, raising=False)
    return set_rank


def test_only_rank_zero_logs_by_default(rank, caplog):
    log = RankedLogger("terrain.test_log")
    with caplog.at_level(logging.INFO, logger="terrain.test_log"):
        rank(1)
        log.info("from rank %d", 1)
        rank(0)
        log.info("from rank %d", 0)
    assert [r.getMessage() for r in caplog.records] == ["from rank 0"]


def test_every_rank_logs_with_its_rank_when_asked(rank, caplog):
    log = RankedLogger("terrain.test_log", rank_zero_only=False)
    with caplog.at_level(logging.INFO, logger="terrain.test_log"):
        for r in (0, 1):
            rank(r)
            log.warning("cache %s", "ready")
    assert [r.getMessage() for r in caplog.records] == ["[rank 0] cache ready", "[rank 1] cache ready"]
