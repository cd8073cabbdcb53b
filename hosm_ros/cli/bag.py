"""``hosm bag``: inspect, plot, export, measure, compare and repair bags (like ``ros2 bag``)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from hosm_ros.bag.reader import format_info, info
from hosm_ros.bag.writer import BagError


BAG_HELP = 'bag directory, or one .mcap file (as ros2 bag info takes)'


def add_parser(verbs: argparse._SubParsersAction) -> None:
    p = verbs.add_parser('bag', help='inspect, plot, export, measure, compare and repair bags')
    sub = p.add_subparsers(dest='action', required=True, metavar='ACTION')
    a = sub.add_parser('info', help='topics, types, counts and duration of a bag, and the run it holds')
    a.add_argument('bag', help=BAG_HELP)
    a.set_defaults(func=_info)
    a = sub.add_parser('summary', help='how a hosm run went: tracking error per set point, peak |u|')
    a.add_argument('bag', help=BAG_HELP)
    a.set_defaults(func=_summary)
    a = sub.add_parser('plot', help='PNG/SVG figures: output vs reference, u, s, phase portrait (s, s\')')
    a.add_argument('bag', help=BAG_HELP)
    a.add_argument('-o', '--output', help='file stem (default: <bag>/plots/run; for a file: <file stem>_plots/run)')
    a.add_argument('--format', nargs='+', default=['png', 'svg'], choices=['png', 'svg', 'pdf'])
    a.add_argument('--signal', action='append', default=[], metavar='TOPIC:FIELD',
                   help='add a field to a panel of its own, e.g. /plant/state:output.omega (repeatable)')
    a.set_defaults(func=_plot)
    a = sub.add_parser('export', help='CSV (or Parquet) per topic, one column per field, time in s')
    a.add_argument('bag', help=BAG_HELP)
    a.add_argument('-o', '--output', help='folder (default: <bag>/export; for a file: <file stem>_export)')
    a.add_argument('--topics', nargs='+', help='topics to export (default: every hosm topic and /clock)')
    a.add_argument('--format', default='csv', choices=['csv', 'parquet'])
    a.set_defaults(func=_export)
    a = sub.add_parser('metrics', help='figures of merit per controller segment')
    a.add_argument('bag', help=BAG_HELP)
    a.add_argument('--band', type=float, default=0.02, help='settling band, fraction of the step (0.02)')
    a.add_argument('--hf-cutoff', type=float, default=50.0, help='chattering: power above this, Hz (50)')
    a.add_argument('--csv', help='also write the table to this CSV file')
    a.set_defaults(func=_metrics)
    a = sub.add_parser('compare', help='metrics of two runs side by side, and overlaid plots')
    a.add_argument('bag_a', help=BAG_HELP)
    a.add_argument('bag_b', help=BAG_HELP)
    a.add_argument('-o', '--output', help='figure stem (default: <bag_a>/plots/compare)')
    a.add_argument('--format', nargs='+', default=['png', 'svg'], choices=['png', 'svg', 'pdf'])
    a.set_defaults(func=_compare)
    a = sub.add_parser('reindex', help='recover a bag whose recorder was killed: rebuild index and metadata')
    a.add_argument('bag', help='bag directory, or a (cut) .mcap file')
    a.add_argument('-o', '--output', help='recovered bag to create (default: <bag>_reindexed)')
    a.set_defaults(func=_reindex)


def _report(make_text: Callable[[], str], args: argparse.Namespace) -> int:
    """Print what ``make_text()`` returns; a bag that cannot be read is one error line
    (``hosm bag <action>: error: ...``, exit 1), not a traceback."""
    from hosm_ros.cli.errors import CliError, report
    try:
        print(make_text())
    except (BagError, KeyError, RuntimeError) as exc:
        return report(CliError(f'bag {args.action}', str(exc.args[0] if exc.args else exc)))
    return 0


def _load(path: str):
    from hosm_ros.bag.run_data import load
    from hosm_ros.cli.progress import Progress
    with Progress(f'reading {Path(path).name}') as progress:
        return load(path, progress)


def _beside(bag: str, name: str) -> Path:
    """Where a verb writes by default: ``<bag>/<name>``, or ``<file stem>_<name>`` next to an .mcap file."""
    path = Path(bag)
    return path.parent / f'{path.stem}_{name}' if path.is_file() else path / name


def _info(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag.run_data import SUPERVISOR_EVENT, SUPERVISOR_STATUS, supervisor_events
        bag = info(args.bag)
        out = format_info(bag)
        if any(t.msgtype in (SUPERVISOR_EVENT, SUPERVISOR_STATUS) for t in bag.topics):
            events = supervisor_events(args.bag, bag)
            out += f'\nSwitch events:     {len(events)}'
            out += ''.join(f'\n  {e.t:10.4f} s  {e.text}' for e in events)
        return out
    return _report(text, args)


def _summary(args: argparse.Namespace) -> int:
    from hosm_ros.bag.summary import format_summary, summarize
    return _report(lambda: format_summary(summarize(args.bag)), args)


def _signals(items: list[str]) -> list[tuple[str, str]]:
    out = []
    for item in items:
        topic, sep, column = item.rpartition(':')
        if not sep or not topic or not column:
            raise KeyError(f'--signal takes TOPIC:FIELD, not {item!r}')
        out.append((topic, column))
    return out


def _plot(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag import plots
        from hosm_ros.bag.fields import tables
        from hosm_ros.bag.run_data import require_controllers
        signals = _signals(args.signal)
        run = _load(args.bag)
        require_controllers(run, 'plot')
        extra = tables(args.bag, {t for t, _ in signals}) if signals else None
        stem = Path(args.output) if args.output else _beside(args.bag, 'plots') / 'run'
        paths = plots.save(plots.run_figure(run, signals, extra), stem, args.format)
        return '\n'.join(f'wrote {p}' for p in paths)
    return _report(text, args)


def _export(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag.fields import file_name, tables, write_csv, write_parquet
        from hosm_ros.cli.progress import Progress
        bag = info(args.bag)
        known = {t.name for t in bag.topics}
        if not known:
            raise BagError(f'{args.bag} holds no topic: nothing to export')
        topics = args.topics or [t.name for t in bag.topics
                                 if t.msgtype.startswith('hosm_msgs/') or t.name == '/clock']
        if not topics:
            raise BagError(f'{args.bag} has no hosm topic nor /clock to export by default; name the topics with '
                           f'--topics (it has {", ".join(sorted(known))})')
        missing = [t for t in topics if t not in known]
        if missing:
            raise BagError(f'no topic {", ".join(missing)} in {args.bag} (it has {", ".join(sorted(known))})')
        total = sum(t.count for t in bag.topics if t.name in topics)
        with Progress(f'reading {Path(args.bag).name}') as progress:
            found = tables(args.bag, topics, progress, total)
        if not found:
            raise BagError(f'no message on {", ".join(topics)} in {args.bag}: nothing to export')
        folder = Path(args.output) if args.output else _beside(args.bag, 'export')
        folder.mkdir(parents=True, exist_ok=True)
        lines = []
        writer = write_csv if args.format == 'csv' else write_parquet
        with Progress(f'writing {folder.name}', unit='topic') as progress:
            for i, (topic, table) in enumerate(found.items()):
                path = folder / f'{file_name(topic)}.{args.format}'
                writer(table, path)
                progress(i + 1, len(found))
                lines.append(f'wrote {path} ({len(table.time)} rows, {len(table.columns)} columns)')
        lines += [f'{topic}: no message, no file' for topic in topics if topic not in found]
        return '\n'.join(lines)
    return _report(text, args)


def _metrics(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag import metrics
        run = _load(args.bag)
        rows = _segments(args.bag, run, 'measure', args.band, args.hf_cutoff)
        timing = metrics.timing(run)        # realtime runs only
        if args.csv:
            _write_metrics_csv(rows, Path(args.csv), timing.as_dict() if timing else {})
        table = metrics.format_table(rows, f'metrics of {args.bag}')
        return table + '\n' + metrics.format_timing(timing) if timing else table
    return _report(text, args)


def _segments(path: str, run, what: str, band: float = 0.02, hf_cutoff: float = 50.0) -> list:
    """The run's metrics per segment; a bag with no active controller segment is a clear error."""
    from hosm_ros.bag import metrics
    from hosm_ros.bag.run_data import require_controllers
    require_controllers(run, what)
    rows = metrics.segments(run, band, hf_cutoff)
    if not rows:
        raise BagError(f'{path}: no controller was active in this run: nothing to {what}')
    return rows


def _write_metrics_csv(rows, path: Path, run_columns: dict[str, object]) -> None:
    """One row per segment; ``run_columns`` (a realtime run's timing) repeated on every row."""
    import csv
    with path.open('w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=[*rows[0].as_dict(), *run_columns])
        writer.writeheader()
        for row in rows:
            writer.writerow({**row.as_dict(), **run_columns})


def _compare(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag import metrics, plots
        a, b = _load(args.bag_a), _load(args.bag_b)
        ma, mb = _segments(args.bag_a, a, 'compare'), _segments(args.bag_b, b, 'compare')
        la, lb = Path(args.bag_a).name, Path(args.bag_b).name
        lines = [metrics.format_table(ma, f'A: {args.bag_a}'), '', metrics.format_table(mb, f'B: {args.bag_b}'),
                 '', 'B - A, segment by segment:']
        lines.append(f'{"segment":<34}' + ''.join(f'{label:>14}' for _, label in metrics.COLUMNS))
        for i, (x, y) in enumerate(zip(ma, mb)):
            cells = ''.join(f'{metrics.fmt(_diff(getattr(y, k), getattr(x, k))):>14}' for k, _ in metrics.COLUMNS)
            channel = f' {x.channel}' if x.channel else ''
            lines.append(f'{f"#{i}{channel} r={x.reference:.4g}":<34}{cells}')
        stem = Path(args.output) if args.output else _beside(args.bag_a, 'plots') / 'compare'
        lines += [f'wrote {p}' for p in plots.save(plots.compare_figure(a, b, (la, lb)), stem, args.format)]
        return '\n'.join(lines)
    return _report(text, args)


def _diff(b, a):
    return b - a if isinstance(b, int) and isinstance(a, int) else float(b) - float(a)


def _reindex(args: argparse.Namespace) -> int:
    def text() -> str:
        from hosm_ros.bag.repair import reindex
        from hosm_ros.cli.progress import Progress
        with Progress(f'recovering {Path(args.bag).name}', unit='B') as progress:
            report = reindex(Path(args.bag), Path(args.output) if args.output else None, progress)
        return report.describe()
    return _report(text, args)
