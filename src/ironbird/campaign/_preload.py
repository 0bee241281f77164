"""Imported by the local campaign workers' fork server (``campaign.execute._context``): loads the
compiled block kernel once, for every worker forked from the server (``execute.preload_server``)."""

from ironbird.campaign.execute import preload_server

try:
    preload_server()
except Exception:  # the workers then load it themselves (and report the error if it persists)
    pass
