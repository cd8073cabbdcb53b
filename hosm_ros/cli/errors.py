"""One error style for every ``hosm`` verb, as ros2cli has it.

``hosm <verb>: error: <one line>`` on stderr. The exit codes follow ros2cli: a command line
argparse cannot parse is a usage error (exit 2, argparse's own message after the usage);
a well-formed command that names something that does not exist or cannot be used (a node,
an executable, a scenario, a file, a parameter, a value) is a user error, exit 1, as ros2cli's
verbs exit when they return their message (``sys.exit('Node not found')``).

A verb raises :class:`CliError` (through :func:`fail`) wherever it finds the problem;
``hosm``'s main prints the one line and exits with its code, so nothing is half done and no
traceback is shown. :func:`close_matches` gives the "did you mean" part of such a line.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Iterable
from typing import NoReturn

#: Exit code of a user error: a name, node, file, scenario or value that does not exist or fits.
USER_ERROR = 1
#: Exit code of a usage error: argparse's (a missing or unknown argument, a bad choice).
USAGE_ERROR = 2


class CliError(Exception):
    """A user error of ``hosm <verb>``: one line for stderr and the exit code."""

    def __init__(self, verb: str, message: str, code: int = USER_ERROR):
        super().__init__(message)
        self.verb = verb
        self.message = ' '.join(message.split('\n')).strip()
        self.code = code

    def line(self) -> str:
        """The line printed on stderr: ``hosm <verb>: error: <message>``."""
        return f'{prog(self.verb)}: error: {self.message}'


def prog(verb: str) -> str:
    """``hosm <verb>`` (``hosm`` alone when there is no verb), as argparse names the verb's parser."""
    return f'hosm {verb}'.strip()


def fail(verb: str, message: str, code: int = USER_ERROR) -> NoReturn:
    """Stop ``hosm <verb>`` with a one-line error and ``code`` (1: a user error, see the module)."""
    raise CliError(verb, message, code)


def report(error: CliError, stream=None) -> int:
    """Print ``error``'s line on stderr (or ``stream``) and return its exit code."""
    print(error.line(), file=stream or sys.stderr, flush=True)
    return error.code


def close_matches(word: str, choices: Iterable[str], n: int = 3) -> list[str]:
    """The at most ``n`` of ``choices`` closest to ``word`` (difflib), best first; a choice
    that starts with ``word`` or contains it counts as close too (``switch`` for ``motor_switching``)."""
    names = sorted(set(choices))
    found = difflib.get_close_matches(word, names, n=n, cutoff=0.5)   # 0.5: 'uo' finds 'u0'
    if word:
        found += [c for c in names if word.lower() in c.lower() and c not in found]
    return found[:n]


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """``" (did you mean 'a' or 'b'?)"`` for the close matches of ``word``, or ``""`` when none is close."""
    found = close_matches(word, choices)
    if not found:
        return ''
    quoted = [repr(c) for c in found]
    listed = quoted[0] if len(quoted) == 1 else f'{", ".join(quoted[:-1])} or {quoted[-1]}'
    return f' (did you mean {listed}?)'


def unknown(what: str, word: str, choices: Iterable[str], where: str = '', show_all: bool = True) -> str:
    """One line for an unknown name: ``no <what> 'x'<where> (did you mean ...?); available: ...``.

    ``show_all``: list every choice too (short lists such as executables); a long list (the
    scenarios) gives only the close matches and where to see the rest.
    """
    names = sorted(set(choices))
    line = f'no {what} {word!r}{where}{did_you_mean(word, names)}'
    if show_all:
        line += f'; available: {", ".join(names) or "none"}'
    return line
