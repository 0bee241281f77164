"""The console's web server: one page, a JSON API and a WebSocket (Starlette on uvicorn).

* ``GET /``: the page (``static/index.html``: tiles, health, plots with uPlot, fault injection,
  event log, recorder); ``/static/*`` its scripts and uPlot;
* ``GET /api/meta``: the rig's layout (actuators, signals, units, faults and their ranges);
* ``POST /api/command``: a fault command (``{"kind": "set", "actuator", "fault", "value",
  "onset": "now" | seconds, "ramp_s"}`` or ``{"kind": "clear"}``), checked here, sent through the
  mailbox, answered with the loop's verdict;
* ``POST /api/record/start`` (``{"signals": [...], "rate": "frame" | "step"}``; the step rate
  records one EMA's outputs after every step) and ``/api/record/stop``;
* ``GET /api/events``, ``GET /api/state``;
* ``WS /ws``: 25 pushes a second (tiles, health, new chart samples for the signals the page
  subscribed to with ``{"subscribe": [...]}``), the histograms twice a second.

Security: the server binds to 127.0.0.1 unless told otherwise; with a token (required for any
other address) every HTTP request and the WebSocket must carry it (``?token=``, the cookie the
page gets on its first load, or ``Authorization: Bearer``); anything else gets 401 / a refused
handshake.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import math
import socket
import sys
from pathlib import Path
from urllib.parse import parse_qs

from ironbird.console.state import ConsoleError, ConsoleState
from ironbird.rt import telemetry as TM

STATIC = Path(__file__).resolve().parent / "static"
TICK_S = 0.04  # 25 pushes per second
COOKIE = "ironbird_console_token"


def _jsonable(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def _dumps(obj) -> str:
    return json.dumps(_jsonable(obj), separators=(",", ":"))


class TokenGate:
    """ASGI middleware: every HTTP request and WebSocket handshake must carry the token."""

    def __init__(self, app, token: str | None):
        self.app = app
        self.token = token

    def _ok(self, scope) -> tuple[bool, bool]:
        """(authorised, token came in the query)"""
        if self.token is None:
            return True, False
        q = parse_qs(scope.get("query_string", b"").decode())
        if any(hmac.compare_digest(t, self.token) for t in q.get("token", [])):
            return True, True
        for k, v in scope.get("headers", []):
            if k == b"authorization" and v.decode().startswith("Bearer "):
                if hmac.compare_digest(v.decode()[7:], self.token):
                    return True, False
            if k == b"cookie":
                for part in v.decode().split(";"):
                    name, _, val = part.strip().partition("=")
                    if name == COOKIE and hmac.compare_digest(val, self.token):
                        return True, False
        return False, False

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        ok, in_query = self._ok(scope)
        if not ok:
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008})
                return
            body = b"ironbird console: a valid token is required (?token=... or Authorization: Bearer)\n"
            await send(
                {
                    "type": "http.response.start",
                    "status": 401,
                    "headers": [
                        (b"content-type", b"text/plain"),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
            return
        if in_query and scope["type"] == "http":
            cookie = f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict".encode()

            async def send_cookie(msg):
                if msg["type"] == "http.response.start":
                    msg = {**msg, "headers": [*msg.get("headers", []), (b"set-cookie", cookie)]}
                await send(msg)

            return await self.app(scope, receive, send_cookie)
        return await self.app(scope, receive, send)


class Hub:
    """The tick loop and the connected pages."""

    def __init__(self, state: ConsoleState):
        self.state = state
        self.clients: dict = {}  # websocket -> {"cols": [...], "queue": asyncio.Queue}
        self._task = None
        self.ticks = 0

    async def run(self) -> None:
        st = self.state
        while True:
            try:
                rows = st.poll()
                self.ticks += 1
                if self.clients:
                    base = {
                        "type": "tick",
                        "running": st.running(),
                        "tiles": st.tiles(),
                        "health": st.health(),
                        "events": len(st.events),
                        "recording": None
                        if st.recorder is None
                        else {"path": str(st.recorder.path), "frames": st.recorder.rows},
                    }
                    if self.ticks % 12 == 0:
                        base["hist"] = st.histograms()
                    for c in list(self.clients.values()):
                        msg = dict(base, chart=st.chart(rows, c["cols"]))
                        q = c["queue"]
                        if q.full():  # a slow page drops ticks, never blocks the others
                            c["dropped"] += 1
                            continue
                        q.put_nowait(_dumps(msg))
            except Exception as exc:
                print(f"ironbird console: tick failed: {exc!r}", file=sys.stderr, flush=True)
            await asyncio.sleep(TICK_S)


def build_app(state: ConsoleState, token: str | None = None):
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, Response
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect

    hub = Hub(state)

    def origin(request) -> str:
        c = request.client
        return f"page {c.host}:{c.port}" if c else "page"

    async def index(request: Request):
        return FileResponse(STATIC / "index.html", headers={"cache-control": "no-store"})

    async def meta(request: Request):
        return Response(_dumps(state.meta), media_type="application/json")

    async def events(request: Request):
        return Response(_dumps(state.events), media_type="application/json")

    async def api_state(request: Request):
        return Response(
            _dumps(
                {
                    "running": state.running(),
                    "telemetry": state.seg.name,
                    "tiles": state.tiles(),
                    "health": state.health(),
                    "recording": None if state.recorder is None else str(state.recorder.path),
                    "last_recording": state.last_recording,
                }
            ),
            media_type="application/json",
        )

    async def command(request: Request):
        try:
            body = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError):
            body = None
        who = origin(request)
        try:
            rec, desc = state.parse_command(body)
        except ConsoleError as exc:
            ev = state.refuse({"command": str(body)[:200]}, str(exc), who)
            return JSONResponse({"ok": False, "message": str(exc), "event": ev}, status_code=400)
        why = state.refusal(rec)
        if why is None and not state.running():
            why = "the real-time loop is not running"
        if why is not None:
            ev = state.refuse(desc, why, who)
            return JSONResponse({"ok": False, "message": why, "event": ev}, status_code=400)
        cid = state.mailbox.send(*[float(rec[i]) for i in (TM.MB_KIND, TM.MB_ACT, TM.MB_FAULT, TM.MB_VALUE)],
                                 onset=float(rec[TM.MB_ONSET]), ramp=float(rec[TM.MB_RAMP]))  # fmt: skip
        if cid is None:
            ev = state.refuse(desc, TM.REASONS[TM.R_FULL], who)
            return JSONResponse({"ok": False, "message": TM.REASONS[TM.R_FULL], "event": ev}, status_code=503)
        res = None
        for _ in range(200):  # the loop takes it at its next frame (2 ms); 2 s at most
            res = state.mailbox.result(cid)
            if res is not None:
                break
            await asyncio.sleep(0.01)
        if res is None:
            ev = state.log("command", origin=who, result="sent, no answer from the loop", **desc)
            return JSONResponse(
                {"ok": False, "message": "no answer from the loop", "event": ev}, status_code=504
            )
        code, frame, t = res
        if code == TM.OK:
            ev = state.log("command", origin=who, result="accepted", frame=frame, loop_time_s=t, **desc)
            when = "now" if desc.get("onset_s") is None else f"at {desc['onset_s']:g} s"
            ramp = f", ramp {desc['ramp_s']:g} s" if desc.get("ramp_s") else ""
            what = "clear all" if desc["command"] == "clear all" else (
                f"{desc['fault']} = {desc['value']:g} on {desc['actuator']}, onset {when}{ramp}"
            )  # fmt: skip
            return JSONResponse({"ok": True, "message": f"accepted at frame {frame}: {what}", "event": ev})
        ev = state.log("command", origin=who, result="refused by the loop", message=TM.REASONS[code], **desc)
        return JSONResponse({"ok": False, "message": f"refused by the loop: {TM.REASONS[code]}", "event": ev},
                            status_code=400)  # fmt: skip

    async def record_start(request: Request):
        try:
            body = await request.json()
            signals = body.get("signals") if isinstance(body, dict) else None
            if not isinstance(signals, list) or not all(isinstance(s, str) for s in signals):
                raise ConsoleError('malformed request: expected {"signals": [NAME, ...], "rate": ...}')
            rate = body.get("rate", "frame")
            if not isinstance(rate, str):
                raise ConsoleError(f"malformed record rate {rate!r} (allowed: frame, step)")
            info = state.start_recording(signals, rate=rate)
        except (ConsoleError, json.JSONDecodeError) as exc:
            return JSONResponse({"ok": False, "message": str(exc)}, status_code=400)
        return JSONResponse({"ok": True, **info})

    async def record_stop(request: Request):
        try:
            state.poll()  # every frame published up to now
            info = state.stop_recording()
        except ConsoleError as exc:
            return JSONResponse({"ok": False, "message": str(exc)}, status_code=400)
        return JSONResponse({"ok": True, **_jsonable(info)})

    async def ws_endpoint(ws: WebSocket):
        await ws.accept()
        q: asyncio.Queue = asyncio.Queue(maxsize=8)
        hub.clients[ws] = {"cols": [], "queue": q, "dropped": 0}
        await ws.send_text(_dumps({"type": "hello", "meta": state.meta, "hist": state.histograms()}))

        async def sender():
            while True:
                await ws.send_text(await q.get())

        task = asyncio.create_task(sender())
        try:
            while True:
                msg = json.loads(await ws.receive_text())
                if isinstance(msg, dict) and isinstance(msg.get("subscribe"), list):
                    cols = []
                    for key in msg["subscribe"][:32]:
                        try:
                            cols.append(state.column(str(key))[0])
                        except ConsoleError:
                            pass
                    hub.clients[ws]["cols"] = cols
        except (WebSocketDisconnect, RuntimeError, json.JSONDecodeError):
            pass
        finally:
            task.cancel()
            hub.clients.pop(ws, None)

    @contextlib.asynccontextmanager
    async def lifespan(app):
        hub._task = asyncio.create_task(hub.run())
        try:
            yield
        finally:
            hub._task.cancel()

    app = Starlette(
        routes=[
            Route("/", index),
            Route("/api/meta", meta),
            Route("/api/events", events),
            Route("/api/state", api_state),
            Route("/api/command", command, methods=["POST"]),
            Route("/api/record/start", record_start, methods=["POST"]),
            Route("/api/record/stop", record_stop, methods=["POST"]),
            WebSocketRoute("/ws", ws_endpoint),
            Mount("/static", StaticFiles(directory=STATIC), name="static"),
        ],
        lifespan=lifespan,
    )
    app.state.hub = hub
    return TokenGate(app, token)


def is_loopback(host: str) -> bool:
    import ipaddress

    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def open_listener(host: str, port: int) -> socket.socket:
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    s = socket.socket(fam, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind((host, port))
    s.listen(64)
    s.setblocking(False)
    return s


def url_of(sock: socket.socket, token: str | None) -> str:
    host, port = sock.getsockname()[:2]
    h = f"[{host}]" if ":" in host else host
    if host in ("0.0.0.0", "::"):
        h = socket.gethostname()
    return f"http://{h}:{port}/" + (f"?token={token}" if token else "")


def serve_console(state: ConsoleState, sock: socket.socket, token: str | None, watch_pid: int | None = None):
    """Run the web server on ``sock`` until interrupted (or until ``watch_pid`` is gone)."""
    import os

    import uvicorn

    app = build_app(state, token)
    from uvicorn.config import WS_PROTOCOLS

    ws = "websockets-sansio" if "websockets-sansio" in WS_PROTOCOLS else "websockets"
    config = uvicorn.Config(app, log_level="warning", ws=ws, lifespan="on", access_log=False)
    server = uvicorn.Server(config)

    async def main():
        async def watch():
            while True:
                await asyncio.sleep(0.5)
                if watch_pid is not None:
                    try:
                        os.kill(watch_pid, 0)
                    except ProcessLookupError:
                        server.should_exit = True
                        return

        w = asyncio.create_task(watch())
        try:
            await server.serve(sockets=[sock])
        finally:
            w.cancel()

    state.start_drain()  # the ring is small: a thread keeps the console from falling a ring behind
    try:
        asyncio.run(main())
    finally:
        state.stop_drain()
    if state.recorder is not None:
        state.stop_recording()
