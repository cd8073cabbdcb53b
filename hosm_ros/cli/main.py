"""``hosm``: run nodes, set parameters, inspect bags and launch scenarios.

The verbs and their argument order follow the ros2 CLI, so habits carry over::

    hosm run [hosm_ros] <executable> [--ros-args ...]
    hosm param list|get|set|describe|dump|load <node> ...
    hosm bag info <bag>
    hosm launch <scenario> [--bag-dir DIR] [--timeout S]
"""

from __future__ import annotations

import argparse
import sys

from hosm_ros.environment import ensure_ament_prefix


def build_parser() -> argparse.ArgumentParser:
    from hosm_ros.cli import bag, launch, param, run
    parser = argparse.ArgumentParser(prog='hosm', description=__doc__.split('\n\n')[0])
    verbs = parser.add_subparsers(dest='verb', required=True, metavar='VERB')
    for module in (run, param, bag, launch):
        module.add_parser(verbs)
    return parser


def main(argv: list[str] | None = None) -> int:
    ensure_ament_prefix()
    argv = sys.argv[1:] if argv is None else argv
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
