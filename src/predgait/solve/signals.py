"""Install signal handlers for the length of a ``with`` block (main thread only) and restore
the previous ones afterwards; shared by the solve's stop/switch requests and the parallel
multi-start's forwarding."""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Callable, Mapping

__all__ = ["handlers"]


@contextmanager
def handlers(table: Mapping[int, Callable]):
    """Install ``table`` (signal number → handler) while the block runs. Outside the main
    thread (where Python cannot install handlers) it installs nothing."""
    saved = {}
    if threading.current_thread() is threading.main_thread():
        for sig, fn in table.items():
            saved[sig] = signal.signal(sig, fn)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)
