"""Imported by the local campaign workers' fork server (``campaign.execute._context``): loads the
compiled block kernel once, for every worker forked from the server (``execute.preload_server``)."""

import signal
import sys
from multiprocessing import forkserver


def _imported_by_the_fork_server() -> bool:
    """True when ``multiprocessing.forkserver.main`` is importing this module (its preload list),
    not another importer (a test that imports every module, a user): the stack is walked up to its
    bottom, a bounded depth."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code is forkserver.main.__code__:
            return True
        frame = frame.f_back
    return False


if _imported_by_the_fork_server():
    # Ctrl-C reaches the whole process group, and the campaign process stops the pool: a worker
    # must ignore SIGINT from its first instruction, not only from its initializer on (a worker
    # forked while the signal landed printed "Exception in initializer" with a KeyboardInterrupt).
    # The fork server restores in each child the handlers it found after its preload: SIG_IGN.
    # Only there: a SIG_IGN set in any other process would be inherited by its subprocesses.
    signal.signal(signal.SIGINT, signal.SIG_IGN)

from ironbird.campaign.execute import preload_server  # noqa: E402  (after the signal: the load takes time)

try:
    preload_server()
except Exception:  # the workers then load it themselves (and report the error if it persists)
    pass
