"""The start of a run waits for its listeners, once, and never for ever (no ROS here).

A node that publishes a run's data (the plant its states, a controller or the supervisor its
commands) holds its first message until everyone who must see the whole run listens, so that
the bag starts at step 0. Two things are waited for on each topic:

- a number of matched subscribers (``required``: ``required_subscribers`` and friends, what a
  user starting nodes by hand gives), and
- by name, the nodes that must be among them (``readers``: ``required_readers``, which
  ``hosm launch`` gives). A count alone lets a viewer that happens to listen (Foxglove, ``ros2
  topic echo``, a test's probe) stand in for the recorder, and the recorder then misses the
  start; a name cannot be stood in for.

The wait is bounded: once ``timeout`` has passed the start goes on, with a warning that names
who is missing. Once open the gate stays open: :meth:`StartGate.losses` only reports a
listener that left (a dead recorder), it never holds the loop.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping


def node_names(namespace: str, name: str) -> set[str]:
    """The names a node answers to in ``required_readers``: its name and its full name."""
    return {name, f'{namespace.rstrip("/")}/{name}'}


class StartGate:
    """Listeners to wait for before a node's first message, and only then.

    ``required`` maps each topic to the number of subscribers to wait for, ``readers`` each
    topic to the node names that must listen on it. :meth:`check` says whether the start may go
    on: when all of them listen, or once ``timeout`` has passed since ``created_at`` (then
    :attr:`warning` names what is missing, once).
    """

    def __init__(self, required: Mapping[str, int], created_at: float,
                 readers: Mapping[str, Collection[str]] | None = None):
        self.required = dict(required)
        self.readers = {t: tuple(names) for t, names in (readers or {}).items()}
        self.created_at = created_at
        self.opened_at: float | None = None
        self.warning = ''
        self._peak: dict[str, int] = {}

    @property
    def open(self) -> bool:
        return self.opened_at is not None

    @property
    def named(self) -> list[str]:
        """The topics with named readers: those whose listeners' names :meth:`check` needs."""
        return [t for t, names in self.readers.items() if names]

    def missing(self, counts: Mapping[str, int], present: Mapping[str, Iterable[str]]) -> list[str]:
        """What the start still waits for, one entry per topic short of listeners."""
        short = []
        for topic in dict.fromkeys([*self.required, *self.readers]):
            have, need = counts.get(topic, 0), self.required.get(topic, 0)
            listening = set(present.get(topic, ()))
            absent = [n for n in self.readers.get(topic, ()) if n not in listening]
            if have < need or absent:
                what = f'{topic}: {have} of {need}'
                short.append(what + (f' ({", ".join(absent)} not listening)' if absent else ''))
        return short

    def check(self, counts: Mapping[str, int], now: float, timeout: float,
              present: Mapping[str, Iterable[str]] | None = None) -> bool:
        """Whether the start may go on. ``counts`` are the matched subscribers of each topic,
        ``present`` the names of the nodes that subscribe to each topic of :attr:`named`."""
        self.warning = ''
        if self.open:
            return True
        short = self.missing(counts, present or {})
        if short and not (timeout and now - self.created_at > timeout):
            return False
        if short:
            self.warning = (f'after {timeout:g} s (wall) not every required subscriber listens '
                            f'({"; ".join(short)}); starting anyway (who joins later misses the start)')
        self.opened_at = now
        self._peak = dict(counts)
        return True

    def losses(self, counts: Mapping[str, int]) -> list[str]:
        """Once open: the topics that lost subscribers since the most seen (each drop once)."""
        if not self.open:
            return []
        lost = [f'{t}: {n} subscriber(s), {self._peak[t]} before: an observer left (a recorder or viewer stopped or '
                'died); the run goes on without it' for t, n in counts.items() if n < self._peak.get(t, 0)]
        self._peak = {t: n for t, n in counts.items()}
        return lost
