"""Imported by the local campaign workers' fork server (``campaign.execute._context``): loads the
compiled block kernel once, for every worker forked from the server (``execute.preload_server``)."""

import signal

# Ctrl-C reaches the whole process group, and the campaign process stops the pool: a worker must
# ignore SIGINT from its first instruction, not only from its initializer on (a worker forked
# while the signal lands printed "Exception in initializer" with a KeyboardInterrupt).  The fork
# server restores in each child the handlers it found after importing this module: SIG_IGN.
signal.signal(signal.SIGINT, signal.SIG_IGN)

from ironbird.campaign.execute import preload_server  # noqa: E402  (after the signal: the load takes time)

try:
    preload_server()
except Exception:  # the workers then load it themselves (and report the error if it persists)
    pass
