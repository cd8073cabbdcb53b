"""The optional SCHED_FIFO priority: what the environment asks for, and what applying it does."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from hosm_ros import realtime


@pytest.mark.parametrize('text, expected', [('', 0), ('  ', 0), ('0', 0), ('1', 1), ('80', 80), (' 99 ', 99)])
def test_requested_reads_the_priority(text: str, expected: int) -> None:
    assert realtime.requested({realtime.PRIORITY_ENV: text}) == expected


def test_unset_asks_for_nothing() -> None:
    assert realtime.requested({}) == 0
    assert realtime.apply_from_environment({}) == ''


@pytest.mark.parametrize('text', ['100', '-1', 'high', '1.5'])
def test_a_bad_priority_is_refused_with_its_range(text: str) -> None:
    with pytest.raises(realtime.PriorityError, match=r'1\.\.99'):
        realtime.requested({realtime.PRIORITY_ENV: text})


def _in_child(code: str) -> str:
    """Run ``code`` in a fresh interpreter (the policy is per process: the test runner keeps its own)."""
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60, check=True)
    return out.stdout.strip()


@pytest.mark.skipif(not hasattr(os, 'sched_setscheduler'), reason='no sched_setscheduler on this system')
def test_applying_sets_sched_fifo_or_says_why_not() -> None:
    line, policy, inherited = _in_child(
        'import os, threading\n'
        'from hosm_ros import realtime\n'
        'print(realtime.apply_priority(7))\n'
        'print(os.sched_getscheduler(0))\n'
        'seen = []\n'
        't = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0))); t.start(); t.join()\n'
        'print(seen[0])\n').splitlines()
    if line.startswith(realtime.APPLIED):
        assert line == f'{realtime.APPLIED} 7'
        # threads started afterwards (the middleware's) run under the same policy
        assert int(policy) == int(inherited) == os.SCHED_FIFO
    else:
        assert 'normal priority' in line
        assert int(policy) == int(inherited) == os.SCHED_OTHER


def test_zero_applies_nothing() -> None:
    assert realtime.apply_priority(0) == ''


@pytest.mark.skipif(not hasattr(os, 'sched_setscheduler'), reason='no sched_setscheduler on this system')
def test_a_raised_thread_runs_one_priority_above_its_process() -> None:
    line, process, raised, plain = _in_child(
        'import os, threading\n'
        'from hosm_ros import realtime\n'
        'print(realtime.apply_priority(7))\n'
        'print(os.sched_getparam(0).sched_priority)\n'
        'seen = []\n'
        'def raised():\n'
        '    realtime.raise_thread_priority(); seen.append(os.sched_getparam(0).sched_priority)\n'
        't = threading.Thread(target=raised); t.start(); t.join()\n'
        'print(seen[0])\n'
        'print(os.sched_getparam(0).sched_priority)\n').splitlines()
    if line.startswith(realtime.APPLIED):
        assert (int(process), int(raised), int(plain)) == (7, 8, 7), 'only the raised thread moves up'
    else:
        assert int(process) == int(raised) == int(plain) == 0, 'without SCHED_FIFO nothing is raised'
