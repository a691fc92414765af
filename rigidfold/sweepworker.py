"""Dask worker preload of the embedded sweep cluster: the worker ignores SIGINT.

Ctrl-C on a terminal sends SIGINT to the whole foreground process group — the
``rigidfold sweep`` client and its LocalCluster's worker processes alike. The client
cancels the sweep and closes the cluster; the workers must not die first, each with a
KeyboardInterrupt traceback. :func:`rigidfold.sweep.local_cluster` loads this module in
every worker it starts (restarted ones too); workers of an external cluster are left
alone.
"""

from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:  # noqa: ARG001 - the preload hook's signature
    """Called by the worker at start-up (distributed's preload protocol)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
