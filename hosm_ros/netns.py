"""Two computers on one: a pair of Linux network namespaces joined by a veth pair.

A real set-up runs the plant (or the robot) on one computer and the controllers on another
(issue 13, "Across machines"). Two network namespaces are two network stacks, each with its
own ``lo``, interfaces, addresses, ports and routes; a veth pair is a cable between them. DDS
in one namespace cannot reach the other through ``lo`` or shared memory, only over the veth
link's UDP, as between two hosts on one subnet. The test and the benchmark of a run split over
two hosts (``test/integration/test_across_hosts.py``, ``bench/bench_across_hosts.py``) build
such a pair, run the plant in one namespace and every other node in the other
(:class:`SplitRun`: a ``hosm launch`` run whose nodes each start on a host of their own).

Making namespaces needs root (``CAP_SYS_ADMIN`` and ``CAP_NET_ADMIN``) and iproute2's ``ip``:
:func:`unavailable` says why they cannot be made here, :func:`namespace_pair` makes a pair and
always deletes it. The file system, the process ids and ``/etc/machine-id`` stay shared, as
they would not between two machines; the nodes' DDS transport is limited to UDPv4
(``FASTDDS_BUILTIN_TRANSPORTS``), so shared memory, which would need one host, is not used.
No ROS import here.
"""

from __future__ import annotations

import ipaddress
import itertools
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from hosm_ros.cli.launch import Run, _terminate_with_parent

#: The subnet of the veth link (a choice: RFC 1918 private addresses that exist only inside
#: the two namespaces, so they never clash with the host's own networks).
DEFAULT_SUBNET = '10.213.0.0/30'
#: Wall seconds an ``ip`` command may take (a choice: each is a netlink call of milliseconds).
IP_TIMEOUT = 10.0
#: How the nodes find each other across the link: ``static_peers`` (``ROS_STATIC_PEERS`` names
#: the other host, automatic discovery stays on the host's own ``lo``: works where a network
#: drops multicast) or ``multicast`` (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, SPDP multicast
#: 239.255.0.1 on the link).
DISCOVERY = ('static_peers', 'multicast')

_PAIRS = itertools.count()


class NamespaceError(RuntimeError):
    """A namespace, link or address could not be made (the ``ip`` command's own words)."""


def ip_command() -> str | None:
    """Path of iproute2's ``ip`` (root's ``PATH`` has ``/usr/sbin``; a user's may not)."""
    return shutil.which('ip') or next((p for p in ('/usr/sbin/ip', '/sbin/ip') if Path(p).is_file()), None)


def unavailable() -> str:
    """Why network namespaces cannot be made here ('' when they can be tried)."""
    if not sys.platform.startswith('linux'):
        return f'network namespaces are Linux only (this is {sys.platform})'
    if os.geteuid() != 0:
        return 'making network namespaces needs root (CAP_SYS_ADMIN, CAP_NET_ADMIN)'
    if ip_command() is None:
        return "iproute2's ip command is not installed"
    return ''


def _ip(*args: str) -> str:
    """Run ``ip args``, return what it printed; a failure is a :class:`NamespaceError` with ip's message."""
    try:
        done = subprocess.run([ip_command() or 'ip', *args], capture_output=True, text=True, timeout=IP_TIMEOUT,
                              stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        msg = f'ip {" ".join(args)}: {exc}'
        raise NamespaceError(msg) from exc
    if done.returncode != 0:
        msg = f'ip {" ".join(args)}: {done.stderr.strip() or f"exit {done.returncode}"}'
        raise NamespaceError(msg)
    return done.stdout


@dataclass(frozen=True)
class Host:
    """One side of the pair: a namespace, its end of the veth link and that end's address."""

    namespace: str
    interface: str
    address: str

    def command(self, args: Sequence[str]) -> list[str]:
        """``args`` run inside this host's namespace (``ip netns exec`` execs them: same pid)."""
        return [ip_command() or 'ip', 'netns', 'exec', self.namespace, *args]

    def bytes_sent(self) -> int:
        """Bytes this host's veth end has sent so far (the kernel's counter, ``ip -s link``)."""
        out = _ip('-n', self.namespace, '-j', '-s', 'link', 'show', 'dev', self.interface)
        try:
            return int(json.loads(out)[0]['stats64']['tx']['bytes'])
        except (ValueError, LookupError, TypeError) as exc:
            msg = f'ip -s link of {self.interface} in {self.namespace}: no tx byte count ({exc})'
            raise NamespaceError(msg) from exc


@dataclass(frozen=True)
class NamespacePair:
    """Two hosts joined by one veth link on ``subnet``."""

    first: Host
    second: Host
    subnet: str

    def peer(self, host: Host) -> Host:
        """The other host of the pair."""
        return self.second if host == self.first else self.first


def discovery_environment(env: Mapping[str, str], host: Host, peer: Host, discovery: str) -> dict[str, str]:
    """``env`` for a node on ``host`` that must discover the nodes on ``peer``.

    ``static_peers``: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_STATIC_PEERS`` the
    peer's address (ROS 2 "Improved dynamic discovery": static peers are contacted whatever the
    range, OFF excepted); ``multicast``: ``SUBNET`` and no static peers. The nodes' transport is
    UDPv4 only either way.
    """
    if discovery not in DISCOVERY:
        msg = f'discovery {discovery!r}: one of {", ".join(DISCOVERY)}'
        raise ValueError(msg)
    out = dict(env, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    out.pop('ROS_STATIC_PEERS', None)
    if discovery == 'static_peers':
        out.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_STATIC_PEERS=peer.address)
    else:
        out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    return out


def _delete(pair_names: Sequence[str], links: Sequence[str]) -> None:
    """Delete the namespaces (their veth ends go with them, and each end takes its peer) and
    any end still in the caller's namespace; what does not exist is passed over."""
    for name in pair_names:
        if Path('/run/netns', name).exists() or Path('/var/run/netns', name).exists():
            try:
                _ip('netns', 'delete', name)
            except NamespaceError:
                pass   # gone meanwhile, or held: nothing more can be done here
    for link in links:
        if Path('/sys/class/net', link).exists():
            try:
                _ip('link', 'delete', link)
            except NamespaceError:
                pass


@contextmanager
def namespace_pair(subnet: str = DEFAULT_SUBNET) -> Iterator[NamespacePair]:
    """Make two namespaces joined by a veth pair, up, addressed on ``subnet``; delete them at the end.

    The names hold this process's id and a counter (unique per pair and run). In each
    namespace ``lo`` and the veth end are up and multicast (224.0.0.0/4) is routed to the link:
    a namespace has no default route, and multicast sent without an output interface would
    otherwise be unreachable. Stop the processes started in the namespaces before the end:
    a namespace still used by a process lives on, unnamed, until that process exits.

    Raises
    ------
    NamespaceError
        A step failed (ip's message); whatever was made by then is deleted.
    """
    net = ipaddress.ip_network(subnet)
    hosts_on = list(itertools.islice(net.hosts(), 2))
    if len(hosts_on) < 2:
        msg = f'subnet {subnet} has fewer than two host addresses'
        raise NamespaceError(msg)
    tag = f'{os.getpid()}n{next(_PAIRS)}'   # the n: pid 12 pair 34 is not pid 123 pair 4
    names, links = (f'hosm{tag}a', f'hosm{tag}b'), (f'hv{tag}a', f'hv{tag}b')   # links: <= 15 chars
    pair = NamespacePair(*(Host(n, link, str(addr)) for n, link, addr in zip(names, links, hosts_on, strict=True)),
                         subnet=str(net))
    try:
        for name in names:
            _ip('netns', 'add', name)
        _ip('link', 'add', links[0], 'type', 'veth', 'peer', 'name', links[1])
        for host in (pair.first, pair.second):
            _ip('link', 'set', host.interface, 'netns', host.namespace)
            _ip('-n', host.namespace, 'addr', 'add', f'{host.address}/{net.prefixlen}', 'dev', host.interface)
            _ip('-n', host.namespace, 'link', 'set', 'lo', 'up')
            _ip('-n', host.namespace, 'link', 'set', host.interface, 'up', 'multicast', 'on')
            _ip('-n', host.namespace, 'route', 'add', '224.0.0.0/4', 'dev', host.interface)
        yield pair
    finally:
        _delete(names, links)


@dataclass(frozen=True)
class SplitOutcome:
    """How a split run ended: ``ok`` and why (``hosm launch``'s words), the nodes' stop
    problems and their logs."""

    ok: bool
    why: str
    problems: tuple[str, ...]
    logs: Mapping[str, str]

    def report(self) -> str:
        """Everything worth reading when the run did not go well, the plant's log first."""
        lines = [f'{self.why}; ' + ('; '.join(self.problems) or 'every node stopped cleanly')]
        lines += [f'--- {name}\n{text[-2500:]}' for name, text in self.logs.items()]
        return '\n'.join(lines)


class SplitRun(Run):
    """A ``hosm launch`` run (the same nodes, parameter files and order) whose nodes each start
    on a host of their own, with that host's environment; each node's output goes to
    ``<logs>/<node>.log``.

    ``placement`` maps a node name (``recorder`` included) to ``(command prefix, environment)``:
    ``(host.command([]), discovery_environment(...))`` for a namespace, ``([], env)`` for the
    caller's own host. A node not in it starts as ``hosm launch`` starts it. :meth:`start`
    starts the nodes and returns; :meth:`complete` waits for the end and stops them.
    """

    def __init__(self, *args: object, placement: Mapping[str, tuple[Sequence[str], Mapping[str, str]]],
                 logs: Path, **kwargs: object):
        super().__init__(*args, **kwargs)
        self.placement = dict(placement)
        self.logs = logs
        logs.mkdir(parents=True, exist_ok=True)

    def log(self, name: str) -> str:
        """What node ``name`` wrote so far ('' before it started)."""
        path = self.logs / f'{name}.log'
        return path.read_text(errors='replace') if path.is_file() else ''

    def complete(self, timeout: float) -> SplitOutcome:
        """Wait until the plant finished (or a node failed, or ``timeout`` wall seconds passed),
        then stop every node, the recorder last (the bag is then closed)."""
        try:
            ok, why = self.wait(timeout)
        finally:
            problems = self.stop()
        names = [*self.placement, *(n for n in self.procs if n not in self.placement)]
        return SplitOutcome(ok, why, tuple(problems), {name: self.log(name) for name in names})

    def spawn(self, name: str, cmd: list[str]) -> None:
        if self.stop_requested():
            return
        prefix, env = self.placement.get(name, ((), self.env))
        with (self.logs / f'{name}.log').open('wb') as out:   # the child holds its own descriptor
            self.procs[name] = subprocess.Popen([*prefix, *cmd], env=dict(env), stdout=out, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL, start_new_session=True,
                                                preexec_fn=_terminate_with_parent)


def split_run(scenario: str, bag: Path, env: Mapping[str, str], pair: NamespacePair | None,
              discovery: str = 'static_peers', duration: float | None = None,
              overrides: Mapping[str, Mapping[str, object]] | None = None, logs: Path | None = None,
              run_id: str = '') -> SplitRun:
    """The run of ``scenario`` (a name in params/scenarios or a path), recorded to ``bag``, with
    the plant on ``pair.first`` and every other node (controllers, supervisor, recorder) on
    ``pair.second``, found by ``discovery``; with ``pair`` None every node on this host with
    ``env``. Not started. The nodes get exactly the parameters ``hosm launch`` gives them, with
    ``overrides`` (node -> name -> value) as its ``--set``; logs go to ``logs`` (by default
    ``<bag>_logs`` beside the bag).
    """
    from hosm_ros import scenario as scenario_mod
    from hosm_ros.cli.launch import params_dir
    from hosm_ros.environment import prepare
    from hosm_ros.runs import new_run_id
    prepare()   # the ament index of this environment, where the scenarios are
    pdir = params_dir()
    scn = scenario_mod.load(scenario_mod.find(scenario, pdir), pdir)
    if duration is not None:
        scn = replace(scn, duration=duration)
    names = [node.name for node in scn.nodes] + ['recorder']
    if pair is None:
        placement = {name: ((), env) for name in names}
    else:
        sides = {host.namespace: (host.command([]), discovery_environment(env, host, pair.peer(host), discovery))
                 for host in (pair.first, pair.second)}
        placement = {name: sides[(pair.first if name == scn.plant.name else pair.second).namespace]
                     for name in names}
    given = {node: dict(values) for node, values in (overrides or {}).items()}
    return SplitRun(scn, bag, given, dict(env), run_id or new_run_id(scn.name), placement=placement,
                    logs=logs or bag.parent / f'{bag.name}_logs')
