# PYTHON_ARGCOMPLETE_OK
"""``hosm``: run nodes, set parameters, inspect bags and launch scenarios.

The verbs and their argument order follow the ros2 CLI, so habits carry over::

    hosm run [--prefix P] [hosm_ros] <executable> [--ros-args ...]
    hosm param list|get|set|describe|dump|load <node> ...
    hosm bag info|summary|plot|export|metrics|compare|reindex <bag>
    hosm launch <scenario> [--bag-dir DIR] [--timeout S] [--set NODE:NAME=VALUE]
    hosm launch --list   (or: hosm scenarios)
    hosm design <scenario> [--envelope FILE] [--range NAME=LO:HI] [--out FILE] [--verify]
    hosm sweep <scenario> [--grid T=LO:HI:N] [--vary T=LAW:A:B -n N] [--out FILE] [--scheduler ADDR]

Errors and exits follow ros2cli (see :mod:`hosm_ros.cli.errors` and ``EPILOG``); shell
completion comes from argcomplete (``eval "$(register-python-argcomplete hosm)"``).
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


DESCRIPTION = 'hosm: run nodes, set parameters, inspect bags and launch scenarios (verbs as in ros2).'

#: What ``hosm --help`` says last: the exits every verb keeps to (those of ros2cli) and completion.
EPILOG = """\
errors and exit codes (as ros2cli):
  0    done
  1    a user error, in one line on stderr "hosm <verb>: error: ..." (an unknown node,
       executable, scenario, parameter, file or value, with the close matches), or a run
       or request that failed
  2    a usage error: argparse's, after the verb's usage (a missing or unknown argument)
  130  stopped by SIGINT (Ctrl-C); 143 by SIGTERM
  hosm launch also exits 2 when its recorder cannot create the bag (nothing was recorded).

shell completion (argcomplete), in bash or zsh:
  eval "$(register-python-argcomplete hosm)"
"""


def version_text() -> str:
    """``hosm <version of hosm_ros> (ROS 2 <distro>)``, the answer to ``hosm --version``."""
    from importlib import metadata
    try:
        version = metadata.version('hosm_ros')
    except metadata.PackageNotFoundError:
        version = 'unknown (hosm_ros is not installed)'
    from hosm_ros.environment import ros_distro
    return f'hosm {version} (ROS 2 {ros_distro()}, Python {sys.version.split()[0]})'


class _VersionAction(argparse.Action):
    """``--version``: the text is looked up only when asked (scanning installed packages takes a moment)."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: object):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help='print the version of hosm_ros and the ROS 2 distribution, then exit')

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from hosm_ros.cli import bag, design, launch, param, run, sweep
    parser = argparse.ArgumentParser(prog='hosm', description=DESCRIPTION, epilog=EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--version', action=_VersionAction)
    verbs = parser.add_subparsers(dest='verb', metavar='VERB')
    for module in (run, param, bag, launch, design, sweep):
        module.add_parser(verbs)
    launch.add_scenarios_parser(verbs)
    _complete_bag_paths(parser)
    return parser


#: Arguments that name a bag (``hosm bag <action> BAG``): completed with folders and .mcap files.
BAG_ARGUMENTS = ('bag', 'bag_a', 'bag_b')


def _subparsers(parser: argparse.ArgumentParser):
    """``parser`` and every verb and sub-verb parser under it."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield from _subparsers(sub)


def _complete_bag_paths(parser: argparse.ArgumentParser) -> None:
    """A bag argument completes as a bag is named: a folder or an .mcap file."""
    try:
        from argcomplete.completers import FilesCompleter
    except ImportError:
        return
    bags = FilesCompleter(allowednames=('mcap',), directories=True)
    for sub in _subparsers(parser):
        for action in sub._actions:
            if action.dest in BAG_ARGUMENTS and not action.option_strings:
                action.completer = bags


def _complete(parser: argparse.ArgumentParser) -> None:
    """Answer the shell's completion request (argcomplete: ``_ARGCOMPLETE`` set) and exit; else nothing."""
    if '_ARGCOMPLETE' not in os.environ:
        return
    try:
        import argcomplete
    except ImportError:
        return
    argcomplete.autocomplete(parser, exclude=['-h', '--help'])


def main(argv: list[str] | None = None) -> int:
    from hosm_ros.cli.errors import CliError, report
    prepare()
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] != ['launch']:
        _ordinary_signals()
    parser = build_parser()
    _complete(parser)
    args = parser.parse_args(argv)
    if args.verb is None:   # `hosm` alone: the help, as `ros2` alone prints it
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except CliError as exc:
        return report(exc)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `hosm param dump /node | head`
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    sys.exit(main())
