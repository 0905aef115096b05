"""Ctrl-C for the ``visarm`` process: remembered from the first instant, so that no library can
lose it.

A Ctrl-C while a C extension is imported surfaces as an ImportError caused by KeyboardInterrupt,
and a library importing with an ``except ImportError:`` fallback swallows it; the run would then
go on to its end. :data:`INTERRUPTED` is set by the signal itself, whatever happens to the
exception, and every verb that runs something checks it (:func:`install_signal_stop`).
"""

from __future__ import annotations

import signal
import threading

#: set by SIGINT (and, once a verb runs, SIGTERM) from the start of the command line on
INTERRUPTED = threading.Event()


def install_early() -> None:
    """From the start: Ctrl-C sets :data:`INTERRUPTED` and raises KeyboardInterrupt as usual."""

    def handler(signum, frame):
        INTERRUPTED.set()
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)


def install_signal_stop() -> threading.Event:
    """From here on SIGINT and SIGTERM only set :data:`INTERRUPTED` (returned), the verb's stop
    request: already set when a Ctrl-C came earlier and was lost on the way."""

    def handler(signum, frame):
        INTERRUPTED.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return INTERRUPTED
