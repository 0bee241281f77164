"""The operator console: a live browser view of a rig running on the real-time executive.

The console is its own process (``ironbird console --attach NAME``, or started by
``ironbird serve/rt/demo --console``): it reads the loop's telemetry ring and writes its command
mailbox (``ironbird.rt.telemetry``, shared memory), and serves one page over HTTP and a WebSocket
(Starlette on uvicorn, plots with uPlot shipped in ``static/``).  docs/console.md has the rest.
"""
