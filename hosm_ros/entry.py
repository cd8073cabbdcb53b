"""Console-script entry points, quiet from the first instant.

A node's imports (rclpy, numpy, the message packages) take a moment; a Ctrl-C or SIGTERM in
that moment would otherwise print a ``KeyboardInterrupt`` traceback from deep inside an
import. Each entry point here installs handlers that end the process quietly, imports the
real ``main`` and hands over to it (which installs its own handlers for a clean shutdown).
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Callable


def _stop_quietly(signum: int, frame: object) -> None:
    """Stopped on request before the node existed: nothing to clean up, so end at once.

    ``os._exit``, not an exception: one raised here could surface in a destructor or a
    callback of the import under way, which Python reports with a traceback.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001  (a flush cut by this very signal: its bytes are lost, not a reason to stay)
            pass
    os._exit(0)


def _lazy(target: str) -> Callable[[], int]:
    module, _, name = target.partition(':')

    def main() -> int:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _stop_quietly)
        return getattr(importlib.import_module(module), name)()
    main.__name__ = name
    main.__doc__ = f'Run {target}.'
    return main


motor_plant = _lazy('hosm_ros.nodes.plant:motor_main')
tanks_plant = _lazy('hosm_ros.nodes.plant:tanks_main')
engine_plant = _lazy('hosm_ros.nodes.plant:engine_main')
abs_plant = _lazy('hosm_ros.nodes.plant:abs_main')
plant = _lazy('hosm_ros.nodes.plant:main')
controller = _lazy('hosm_ros.nodes.controller:main')
recorder = _lazy('hosm_ros.nodes.recorder:main')
supervisor = _lazy('hosm_ros.nodes.supervisor:main')
container = _lazy('hosm_ros.nodes.container:main')
