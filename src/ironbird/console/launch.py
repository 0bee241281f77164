"""Starting a console: the ``--console [HOST:]PORT`` option of ``serve``, ``rt`` and ``demo``, the
token rule, and the console process (``python -m ironbird console --attach NAME ...``)."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
from pathlib import Path

from ironbird.errors import InputError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8800
TOKEN_ENV = "IRONBIRD_CONSOLE_TOKEN"


def parse_console_address(text: str, option: str = "--console") -> tuple[str, int]:
    """``PORT``, ``HOST:PORT`` or ``[IPv6]:PORT`` -> (host, port); loopback when no host is given."""
    t = str(text).strip()
    if t.startswith("["):
        host, sep, port = t[1:].partition("]:")
    elif ":" in t:
        host, sep, port = t.rpartition(":")
    else:
        host, sep, port = DEFAULT_HOST, ":", t
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(
            option,
            "address",
            "must be [HOST:]PORT",
            value=text,
            allowed=f"e.g. {DEFAULT_PORT}, 127.0.0.1:{DEFAULT_PORT}, "
            f"0.0.0.0:{DEFAULT_PORT} (with --console-token)",
        )
    return host, int(port)


def resolve_token(host: str, token: str | None, option: str = "--console-token") -> str | None:
    """The token a console on ``host`` requires: ``token`` (``auto``: a new random one), else the
    environment's ``IRONBIRD_CONSOLE_TOKEN``; a non-loopback host without one is refused."""
    from ironbird.console.app import is_loopback

    token = token or os.environ.get(TOKEN_ENV) or None
    if token == "auto":
        token = secrets.token_urlsafe(18)
    if token is not None and (len(token) < 8 or not token.replace("-", "").replace("_", "").isalnum()):
        raise InputError(
            option, "token", "must be at least 8 letters, digits, - or _", value="<hidden>", allowed="or auto"
        )
    if token is None and not is_loopback(host):
        raise InputError(
            option,
            "token",
            f"a console on the non-loopback address {host} needs a token (every request must carry it)",
            value="none",
            allowed=f"{option} TOKEN, {option} auto (printed at start) or {TOKEN_ENV}=TOKEN",
        )
    return token


def subprocess_env() -> dict:
    from ironbird import _version

    src = str(Path(_version.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def console_command(segment: str, host: str, port: int, record_dir=None, watch_pid=None) -> list[str]:
    cmd = [sys.executable, "-m", "ironbird", "console", "--attach", segment, "--bind", f"{host}:{port}"]
    if host and ":" in host:
        cmd[-1] = f"[{host}]:{port}"
    if record_dir is not None:
        cmd += ["--record-dir", str(record_dir)]
    if watch_pid is not None:
        cmd += ["--watch-pid", str(watch_pid)]
    return cmd


def start_console(segment: str, host: str, port: int, token: str | None, record_dir=None, quiet=False):
    """The console process beside this one (it exits when this process does); the token goes
    through the environment, never the command line."""
    env = subprocess_env()
    if token:
        env[TOKEN_ENV] = token
    else:
        env.pop(TOKEN_ENV, None)
    return subprocess.Popen(
        console_command(segment, host, port, record_dir, watch_pid=os.getpid()),
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL if quiet else None,
        start_new_session=True,  # Ctrl-C in the terminal reaches the loop, which then stops it
    )


def stop_console(proc, timeout_s: float = 5.0) -> None:
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


class ConsoleSession:
    """What ``--console`` adds to a loop: the telemetry publisher (made by ``publisher(runtime,
    server)``, the ``telemetry`` hook of ``link.server.serve``) and the console process beside it.

    ``address``: the ``--console`` value; ``token``: ``--console-token``.  Checked at once (a
    non-loopback address without a token fails here, before the loop starts)."""

    def __init__(
        self, address: str, token=None, record_dir="ironbird_console", status=sys.stderr, slots=None
    ):
        self.host, self.port = parse_console_address(address)
        self.token = resolve_token(self.host, token)
        self.record_dir = record_dir
        self.status = status
        self.slots = slots
        self.pub = None
        self.proc = None

    def publisher(self, runtime, server=None):
        from ironbird.rt.telemetry import DEFAULT_SLOTS, TelemetryPublisher

        link = server.telemetry_link() if server is not None else None
        self.pub = TelemetryPublisher(runtime, link=link, slots=self.slots or DEFAULT_SLOTS)
        if self.status is not None:
            print(
                f"console: telemetry {self.pub.name}; starting the page on {self.host}:{self.port}"
                + (f" (token {self.token})" if self.token else ""),
                file=self.status,
                flush=True,
            )
        self.proc = start_console(self.pub.name, self.host, self.port, self.token, self.record_dir)
        return self.pub

    def close(self) -> None:
        stop_console(self.proc)
        self.proc = None


def free_tcp_port(host: str = DEFAULT_HOST) -> int:
    import socket

    s = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    s.bind((host, 0))
    port = s.getsockname()[1]
    s.close()
    return port


def add_console_options(s, what: str = "the loop") -> None:
    s.add_argument(
        "--console",
        nargs="?",
        const=str(DEFAULT_PORT),
        default=None,
        metavar="[HOST:]PORT",
        help=f"start the operator console (a web page) beside {what}: 127.0.0.1:{DEFAULT_PORT} by "
        "default; a non-loopback HOST needs --console-token",
    )
    s.add_argument(
        "--console-token",
        metavar="TOKEN",
        default=None,
        help=f"token every console request must carry ('auto': a random one, printed; default "
        f"${TOKEN_ENV}); required for a non-loopback --console",
    )
    s.add_argument(
        "--console-record-dir",
        metavar="DIR",
        default="ironbird_console",
        help="where the console's recorder writes (default ./ironbird_console)",
    )


def demo_console(address: str, token=None, record_dir="ironbird_console"):
    """``ironbird demo --console``: (the server's console options, its environment, the URL)."""
    host, port = parse_console_address(address)
    token = resolve_token(host, token)
    port = port or free_tcp_port(host)
    h = f"[{host}]" if ":" in host else host
    extra = ("--console", f"{h}:{port}", "--console-record-dir", str(record_dir))
    env = {TOKEN_ENV: token} if token else {}
    return extra, env, f"http://{h}:{port}/" + (f"?token={token}" if token else "")
