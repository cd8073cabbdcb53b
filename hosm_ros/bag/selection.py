"""Which topics a recorder takes: an explicit list, an include and an exclude pattern.

One rule for the recorder, which applies it, and the launcher, which must know which of the
run's topics will have the recorder as a subscriber before it lets the plant start.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class TopicSelection:
    topics: frozenset[str] = frozenset()      # absolute names; empty: every topic
    include: re.Pattern[str] | None = None
    exclude: re.Pattern[str] | None = None

    @classmethod
    def build(cls, topics: Iterable[str] = (), include: str = '', exclude: str = '') -> TopicSelection:
        """Raises ValueError for a pattern that does not compile."""
        try:
            return cls(frozenset(topics), re.compile(include) if include else None,
                       re.compile(exclude) if exclude else None)
        except re.error as exc:
            msg = f'bad topic regular expression: {exc}'
            raise ValueError(msg) from exc

    def selects(self, topic: str) -> bool:
        if self.topics and topic not in self.topics:
            return False
        if self.include and not self.include.search(topic):
            return False
        return not (self.exclude and self.exclude.search(topic))
