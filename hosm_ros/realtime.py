"""An optional real-time scheduling priority for a node process (``SCHED_FIFO``).

A realtime run at 1 kHz shares two cores with the controllers, the recorder and everything
else on the machine; under the default time-sharing policy a step can wait a scheduler slice
(milliseconds). ``SCHED_FIFO`` makes the kernel run a ready node thread before any ordinary one.

``HOSM_RT_PRIORITY=N`` (1-99; ``hosm launch --rt-priority N`` sets it for every node of the
run) asks for it. It is applied before ``rclpy.init``, so that the threads the middleware
starts afterwards inherit the policy (Linux threads inherit their creator's policy). Where the
process may not have it (no root, no ``CAP_SYS_NICE``, no ``RLIMIT_RTPRIO``, not Linux), the
node says so in one line and runs at normal priority: a real-time priority is a wish, never a
reason not to run.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

#: The environment variable that asks for ``SCHED_FIFO`` at this priority.
PRIORITY_ENV = 'HOSM_RT_PRIORITY'
#: The priorities ``SCHED_FIFO`` accepts on Linux (``sched_get_priority_min/max``).
LOWEST, HIGHEST = 1, 99
#: How the line of :func:`apply_priority` begins when the priority was applied.
APPLIED = 'real-time priority: SCHED_FIFO'


class PriorityError(ValueError):
    """A real-time priority that is not a number in LOWEST..HIGHEST."""


def requested(environ: Mapping[str, str] | None = None) -> int:
    """The priority ``HOSM_RT_PRIORITY`` asks for, 0 when unset or empty.

    Raises
    ------
    PriorityError
        The value is not an integer in 1..99 (0 is "off").
    """
    text = (os.environ if environ is None else environ).get(PRIORITY_ENV, '').strip()
    if not text:
        return 0
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value != 0 and not LOWEST <= value <= HIGHEST:
        msg = f'{PRIORITY_ENV}={text!r}: a real-time priority is an integer in {LOWEST}..{HIGHEST} (0: off)'
        raise PriorityError(msg)
    return value


def apply_priority(priority: int) -> str:
    """Put this thread (and the threads it starts later) under ``SCHED_FIFO`` at ``priority``.

    Returns one line for the node's log: what was applied, or why it could not be (the
    process then keeps its normal priority). ``priority`` 0 does nothing and returns ''.
    """
    if not priority:
        return ''
    if not hasattr(os, 'sched_setscheduler'):
        return f'real-time priority {priority} not applied: this system has no SCHED_FIFO; running at normal priority'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return (f'real-time priority {priority} not permitted (SCHED_FIFO needs root, CAP_SYS_NICE or an '
                f'RLIMIT_RTPRIO of at least {priority}, e.g. in /etc/security/limits.conf); '
                'running at normal priority')
    except OSError as exc:
        return f'real-time priority {priority} not applied ({exc.strerror}); running at normal priority'
    return f'{APPLIED} {priority}'


def apply_from_environment(environ: Mapping[str, str] | None = None) -> str:
    """:func:`apply_priority` of what ``HOSM_RT_PRIORITY`` asks for ('' when unset).

    Raises
    ------
    PriorityError
        ``HOSM_RT_PRIORITY`` is not an integer in 0..99.
    """
    return apply_priority(requested(environ))


def raise_thread_priority() -> None:
    """Under ``SCHED_FIFO``, put the calling thread one priority above its process's (Linux
    schedules threads: pid 0 is this thread), for a thread that must not wait behind the
    process's other threads (the realtime plant's stepping thread); otherwise, or where not
    permitted, leave it as it is (the process's priority, which :func:`apply_priority` reported on).
    """
    if not hasattr(os, 'sched_getscheduler') or os.sched_getscheduler(0) != os.SCHED_FIFO:
        return
    priority = os.sched_getparam(0).sched_priority
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO,
                              os.sched_param(min(priority + 1, os.sched_get_priority_max(os.SCHED_FIFO))))
    except OSError:
        pass
