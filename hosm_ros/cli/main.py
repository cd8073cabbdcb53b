"""``hosm``: run nodes, set parameters, inspect bags and launch scenarios.

The verbs and their argument order follow the ros2 CLI, so habits carry over::

    hosm run [hosm_ros] <executable> [--ros-args ...]
    hosm param list|get|set|describe|dump|load <node> ...
    hosm bag info <bag>
    hosm launch <scenario> [--bag-dir DIR] [--timeout S]
"""

from __future__ import annotations

import os
import signal
import sys


def _stop_before_start(signum: int, frame: object) -> None:
    """A stop requested while ``hosm`` is still importing or parsing: end at once, quietly.

    Nothing has been started yet: ``hosm launch`` replaces this handler with its own before
    it starts anything. ``os.write`` and ``os._exit``: a print could be the one this signal
    cut, and an exception raised here could surface in a destructor as a traceback.
    """
    try:
        sys.stdout.flush()
    except Exception:  # noqa: BLE001  (the flush this very signal cut: its bytes are lost)
        pass
    if sys.argv[1:2] == ['launch']:
        os.write(1, b'hosm launch: stopped before the run started; no bag was written\n')
    os._exit(128 + signum)


# First of all: a Ctrl-C or SIGTERM during the imports below ends hosm without a traceback.
for _signal in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_signal, _stop_before_start)

import argparse  # noqa: E402  (after the handlers: importing takes a moment)

from hosm_ros.environment import prepare  # noqa: E402


def _ordinary_signals() -> None:
    """Verbs other than launch stop as Python programs do: KeyboardInterrupt, SIGTERM ends."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def build_parser() -> argparse.ArgumentParser:
    from hosm_ros.cli import bag, launch, param, run
    parser = argparse.ArgumentParser(prog='hosm', description=__doc__.split('\n\n')[0])
    verbs = parser.add_subparsers(dest='verb', required=True, metavar='VERB')
    for module in (run, param, bag, launch):
        module.add_parser(verbs)
    return parser


def main(argv: list[str] | None = None) -> int:
    prepare()
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] != ['launch']:
        _ordinary_signals()
    if argv[:1] == ['run']:  # everything after the executable belongs to it
        from hosm_ros.cli.run import run_executable
        return run_executable(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `hosm param dump /node | head`
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    sys.exit(main())
