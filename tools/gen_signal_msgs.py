#!/usr/bin/env python3
"""Write msg_defs/msg/<Model>Signals.msg for every plant model (plant_sim.signals).

Usage: python tools/gen_signal_msgs.py [--check]. With --check nothing is written: the exit
code is 1 and the stale files are named when a message differs from its model.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plant_sim import MODELS  # noqa: E402
from plant_sim.signals import definitions  # noqa: E402

MSG = ROOT / 'msg_defs' / 'msg'


def main(argv: list[str]) -> int:
    check = '--check' in argv
    stale = []
    for name, text in definitions(MODELS):
        path = MSG / f'{name}.msg'
        if path.exists() and path.read_text() == text:
            continue
        stale.append(path.name)
        if not check:
            path.write_text(text)
    orphans = sorted(p.name for p in MSG.glob('*Signals.msg')
                     if p.stem not in {name for name, _ in definitions(MODELS)})
    if check and (stale or orphans):
        print(f'stale: {", ".join(stale + orphans)}; run python tools/gen_signal_msgs.py', file=sys.stderr)
        return 1
    for name in orphans:
        (MSG / name).unlink()
    print(f'{len(stale)} written, {len(orphans)} removed' if not check else 'up to date')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
