"""Claiming a ROS domain for a run: real lock files, real UDP sockets, a real second process."""

from __future__ import annotations

import os
import socket
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hosm_ros import domain


@pytest.fixture
def free():
    """A domain no one uses right now, held by this test until it hands it over (released)."""
    claim = domain.claim_free(int.from_bytes(os.urandom(1), 'little') % len(domain.SAFE_DOMAINS))
    yield claim
    claim.release()


def hold_port(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', port))
    return sock


def test_ports_follow_the_rtps_mapping():
    # DDSI-RTPS 9.6.1.1 with the default PB=7400, DG=250, PG=2, d0=0, d1=10
    assert domain.discovery_ports(0, 3) == [7400, 7410, 7412, 7414]
    assert domain.discovery_ports(42, 1) == [7400 + 250 * 42, 7400 + 250 * 42 + 10]
    # the highest probed port of the highest safe domain stays below Linux's ephemeral range
    assert max(domain.discovery_ports(domain.SAFE_DOMAINS[-1])) < 32768


def test_the_lock_folder_is_shared_by_every_user():
    folder = domain.lock_dir()
    mode = stat.S_IMODE(folder.stat().st_mode)
    assert mode & 0o777 == 0o777 and mode & stat.S_ISVTX, oct(mode)


def test_a_domain_is_taken_once_per_machine(free):
    first = free.domain
    free.release()
    a = domain.claim_free(first)
    b = domain.claim_free(first)      # a second launcher at the same instant: flock refuses it
    try:
        assert a.domain == first and a.locked and not a.passed_over
        assert b.domain != a.domain and b.locked
        assert f'pid {os.getpid()}' in b.passed_over
    finally:
        a.release()
        b.release()
    again = domain.claim_free(first)   # released: free again
    try:
        assert again.domain == first
    finally:
        again.release()


@pytest.mark.parametrize('participant', [0, 7])
def test_a_dds_participant_makes_a_domain_in_use(free, participant):
    d = free.domain
    free.release()
    sock = hold_port(domain.discovery_ports(d)[1 + participant])   # as a DDS participant holds it
    try:
        assert domain.participants_present(d)
        moved = domain.claim_free(d)
        try:
            assert moved.domain != d and moved.passed_over == 'DDS participants'
        finally:
            moved.release()
    finally:
        sock.close()
    assert not domain.participants_present(d)


def test_a_lock_held_by_another_process_moves_the_run(free, tmp_path):
    d = free.domain
    free.release()
    script = textwrap.dedent(f'''
        import sys
        from hosm_ros import domain
        claim = domain.claim_forced({d})
        print('locked' if claim.locked else 'not locked', flush=True)
        sys.stdin.read()
    ''')
    holder = subprocess.Popen([sys.executable, '-c', script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == 'locked'
        moved = domain.claim_free(d)
        try:
            assert moved.domain != d
            assert moved.passed_over == f'another hosm launch (pid {holder.pid})'
        finally:
            moved.release()
        forced = domain.claim_forced(d)   # forced: runs there all the same, and says who else is on it
        try:
            assert forced.domain == d and not forced.locked
            assert forced.conflict == f'another hosm launch (pid {holder.pid})'
        finally:
            forced.release()
    finally:
        holder.communicate('', timeout=10)
    after = domain.claim_free(d)   # the lock died with its process
    try:
        assert after.domain == d and after.locked
    finally:
        after.release()


def test_a_forced_free_domain_has_no_conflict(free):
    d = free.domain
    free.release()
    forced = domain.claim_forced(d)
    try:
        assert forced.locked and forced.conflict == ''
    finally:
        forced.release()


def test_the_search_goes_up_and_wraps_around():
    order = domain.search_order(100)
    assert order[:3] == [100, 101, 0] and sorted(order) == list(domain.SAFE_DOMAINS)
    high = domain.search_order(150)   # a valid domain above the safe range is tried first, then 0..101
    assert high[0] == 150 and high[1:] == list(domain.SAFE_DOMAINS)


@pytest.mark.parametrize(('value', 'expected'), [(None, 0), ('', 0), ('42', 42), (' 7 ', 7), ('232', 232)])
def test_the_environment_domain(value, expected):
    env = {} if value is None else {'ROS_DOMAIN_ID': value}
    assert domain.environment_domain(env) == expected


@pytest.mark.parametrize('value', ['x', '233', '-1', '1.5'])
def test_a_bad_environment_domain_is_refused_with_the_range(value):
    with pytest.raises(domain.DomainError, match=r'ROS_DOMAIN_ID must be an integer in 0\.\.232'):
        domain.environment_domain({'ROS_DOMAIN_ID': value})


def test_lock_files_are_left_for_the_next_user(free):
    path = Path(domain.lock_dir()) / f'{free.domain}.lock'
    assert stat.S_IMODE(path.stat().st_mode) == 0o666
    assert path.read_text().strip() == str(os.getpid())
