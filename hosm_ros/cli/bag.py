"""``hosm bag``: inspect bags like ``ros2 bag``."""

from __future__ import annotations

import argparse
import sys

from hosm_ros.bag.reader import format_info, info
from hosm_ros.bag.writer import BagError


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser('bag', help='inspect rosbag2 bags')
    sub = p.add_subparsers(dest='action', required=True, metavar='ACTION')
    a = sub.add_parser('info', help='topics, types, counts and duration of a bag')
    a.add_argument('bag', help='bag directory')
    a.set_defaults(func=_info)
    a = sub.add_parser('summary', help='how a hosm run went: tracking error per set point, peak |u|')
    a.add_argument('bag', help='bag directory')
    a.set_defaults(func=_summary)


def _report(make_text) -> int:
    """Print what ``make_text()`` returns; a bag that cannot be read is an error, not a traceback."""
    try:
        print(make_text())
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    return 0


def _info(args: argparse.Namespace) -> int:
    return _report(lambda: format_info(info(args.bag)))


def _summary(args: argparse.Namespace) -> int:
    from hosm_ros.bag.summary import format_summary, summarize
    return _report(lambda: format_summary(summarize(args.bag)))
