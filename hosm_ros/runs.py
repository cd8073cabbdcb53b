"""Which run a node belongs to, so that two runs sharing a ROS domain never drive each other.

Every plant stamps its ``run_id`` on each state; controllers stamp the run of the state they
answer on their commands and statuses; the plant and the supervisor take only their own run's
traffic. ``hosm launch`` gives every node of a run the same id. A node started by hand with an
empty ``run_id`` adopts one: a controller or supervisor the first plant it sees that is still
at step 0 (waiting for its first command: a plant already past it is driven by somebody else).

:class:`RunFilter` holds that rule and says, once per foreign run, what it ignored, so that a
shared domain is reported loudly instead of silently mixing two experiments.
"""

from __future__ import annotations

import secrets

#: Said with every report of foreign traffic: the cure.
ADVICE = 'give each run its own ROS_DOMAIN_ID (hosm launch does by default)'


def new_run_id(prefix: str = 'run') -> str:
    """A run id no other run has: ``<prefix>-<8 hex digits>``."""
    return f'{prefix}-{secrets.token_hex(4)}'


class RunFilter:
    """Accepts the traffic of one run: the one named, or the first suitable one seen.

    ``accept(run_id, step)`` answers whether a message of ``run_id`` (at plant step ``step``,
    for states) belongs to this node's run; ``report`` then holds a sentence to log when the
    message was refused and its run had not been reported yet (else ``''``).
    """

    def __init__(self, run_id: str = '', what: str = 'message'):
        self.run_id = run_id
        self._what = what
        self._reported: set[str] = set()
        self.report = ''
        self.refused = 0

    @property
    def adopted(self) -> bool:
        return bool(self.run_id)

    def accept(self, run_id: str, step: int | None = None) -> bool:
        """Whether a message of ``run_id`` is this run's; adopts a plant at step 0 if none yet."""
        self.report = ''
        if not self.run_id and run_id and (step is None or step == 0):
            self.run_id = run_id
        if run_id and run_id == self.run_id:
            return True
        self.refused += 1
        key = run_id or '<none>'
        if key not in self._reported:
            self._reported.add(key)
            if not self.run_id:
                why = (f'a plant of run {key} is already at step {step}, driven by another controller; '
                       'ignored (set run_id to join it on purpose)')
            elif not run_id:
                why = f'a {self._what} without a run id (this node follows run {self.run_id}); ignored'
            else:
                why = f'a {self._what} of another run ({key}; this node follows run {self.run_id}); ignored'
            self.report = f'{why}: {ADVICE}'
        return False
