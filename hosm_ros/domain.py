"""A ROS domain of its own for one run: no other run on this machine can drive its nodes.

ROS 2 nodes talk to every node with the same ``ROS_DOMAIN_ID`` (0 unless set, shared by
every ROS user of the machine). ``hosm launch`` therefore claims a domain that no one else
on this machine uses, for as long as the launcher lives. A domain is *in use* when

* another ``hosm launch`` holds it: each launcher holds an exclusive ``flock`` on
  ``<tempdir>/hosm_ros_domains/<id>.lock`` (the folder is shared by every user, mode 1777),
  so two launches started at the same instant never get the same domain; or
* a DDS participant of any vendor is on it: the RTPS well-known ports of the domain
  (``7400 + 250 d`` for discovery multicast, ``7400 + 250 d + 10 + 2 p`` for participant
  ``p``'s discovery unicast, UDP) cannot be bound on this host.

Only domains 0..101 are handed out: above them the RTPS ports of Linux run into the
ephemeral port range (the limit the ROS 2 documentation gives). No ROS import here.
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

#: The domains that are safe on Linux (ROS 2 "The ROS_DOMAIN_ID" guide): the ones handed out.
SAFE_DOMAINS = range(0, 102)
#: Every domain id ROS 2 accepts (a domain above 101 works while its ports are free).
VALID_DOMAINS = range(0, 233)
#: Participant ids whose discovery port is probed: a machine rarely has more per domain.
PROBED_PARTICIPANTS = 20
#: RTPS port mapping (DDSI-RTPS 2.x, section 9.6.1.1): PB, DG, PG, d0 (multicast), d1 (unicast).
PORT_BASE, DOMAIN_GAIN, PARTICIPANT_GAIN, MULTICAST_OFFSET, UNICAST_OFFSET = 7400, 250, 2, 0, 10


class DomainError(RuntimeError):
    """No domain could be claimed (all of 0..101 in use, or an invalid domain id)."""


def lock_dir() -> Path:
    """The machine-wide folder of lock files, created sticky and writable by every user."""
    folder = Path(tempfile.gettempdir()) / 'hosm_ros_domains'
    try:
        folder.mkdir(mode=0o1777)
        os.chmod(folder, 0o1777)   # mkdir's mode is cut by the umask
    except FileExistsError:
        pass
    return folder


def discovery_ports(domain: int, participants: int = PROBED_PARTICIPANTS) -> list[int]:
    """The UDP ports a DDS participant of ``domain`` on this host would hold."""
    base = PORT_BASE + DOMAIN_GAIN * domain
    return [base + MULTICAST_OFFSET] + [base + UNICAST_OFFSET + PARTICIPANT_GAIN * p for p in range(participants)]


def participants_present(domain: int) -> bool:
    """Whether a DDS participant on this host holds one of the domain's discovery ports.

    A port that cannot be bound (without SO_REUSEADDR, on every interface) is held by a
    socket of someone: DDS binds them for as long as its participant lives.
    """
    for port in discovery_ports(domain):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(('0.0.0.0', port))
            except OSError as exc:
                if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                    return True
                raise
    return False


@dataclass
class DomainClaim:
    """A domain this process uses; ``locked`` if it holds the domain's lock file."""

    domain: int
    locked: bool = False
    #: Why the domain wanted first was not taken (empty when it was).
    passed_over: str = ''
    #: Set when the domain was forced although someone else uses it.
    conflict: str = ''
    _fd: int | None = field(default=None, repr=False)

    def release(self) -> None:
        """Give the domain back (closing the lock file drops the lock)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            self.locked = False


def _lock(domain: int) -> int | None:
    """The file descriptor of the domain's lock file, locked by us; None if another holds it."""
    path = lock_dir() / f'{domain}.lock'
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:
        fd = os.open(path, os.O_RDONLY)   # another user's file: flock needs no write access
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    try:
        os.fchmod(fd, 0o666)   # the next user's launcher may open it for writing too
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())
    except OSError:
        pass   # a file of another user: locked all the same, just not annotated
    return fd


def holder(domain: int) -> str:
    """Who holds the domain's lock file, as far as it says (its pid), for messages."""
    try:
        pid = (lock_dir() / f'{domain}.lock').read_text(encoding='ascii').strip()
    except (OSError, UnicodeDecodeError):
        pid = ''
    return f'another hosm launch (pid {pid})' if pid.isdigit() else 'another hosm launch'


def check(domain: object) -> int:
    """``domain`` if it is a valid ROS domain id, else a DomainError that says the range."""
    if not isinstance(domain, int) or isinstance(domain, bool) or domain not in VALID_DOMAINS:
        msg = f'a ROS domain id is an integer in {VALID_DOMAINS.start}..{VALID_DOMAINS.stop - 1}, not {domain!r}'
        raise DomainError(msg)
    return domain


def _why_taken(domain: int, fd: int | None) -> str:
    """Who uses ``domain`` besides us ('' if no one), given our attempt at its lock."""
    if fd is None:
        return holder(domain)
    return 'DDS participants' if participants_present(domain) else ''


def search_order(preferred: int) -> list[int]:
    """``preferred`` first, then the safe domains above it, wrapping around to 0."""
    later = [d for d in SAFE_DOMAINS if d > preferred]
    return [preferred, *later, *(d for d in SAFE_DOMAINS if d < preferred)]


def claim_free(preferred: int) -> DomainClaim:
    """Claim ``preferred`` if no one on this machine uses it, else the next free safe domain.

    The lock is taken before the ports are probed, so of two launchers searching at the
    same instant each gets a domain of its own.
    """
    check(preferred)
    first_reason = ''
    for domain in search_order(preferred):
        fd = _lock(domain)
        reason = _why_taken(domain, fd)
        if not reason:
            return DomainClaim(domain, locked=True, passed_over=first_reason, _fd=fd)
        if fd is not None:
            os.close(fd)
        first_reason = first_reason or reason
    msg = f'every ROS domain {SAFE_DOMAINS.start}..{SAFE_DOMAINS.stop - 1} is in use on this machine'
    raise DomainError(msg)


def claim_forced(domain: int, warn: bool = True) -> DomainClaim:
    """Use ``domain`` whatever else uses it; lock it if possible so that others avoid it.

    With ``warn``, ``conflict`` says who else is on it (the run ids keep the runs apart).
    """
    check(domain)
    fd = _lock(domain)
    conflict = _why_taken(domain, fd) if warn else ''
    return DomainClaim(domain, locked=fd is not None, conflict=conflict, _fd=fd)


def environment_domain(environ: dict[str, str] | os._Environ[str]) -> int:
    """The environment's ROS_DOMAIN_ID (0 when unset or empty, as in ROS 2)."""
    text = environ.get('ROS_DOMAIN_ID', '').strip()
    if not text:
        return 0
    try:
        return check(int(text))
    except (ValueError, DomainError):
        msg = f'ROS_DOMAIN_ID must be an integer in {VALID_DOMAINS.start}..{VALID_DOMAINS.stop - 1}, not {text!r}'
        raise DomainError(msg) from None
