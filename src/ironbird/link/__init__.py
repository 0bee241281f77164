"""The iron-bird link: a rig of simulated actuators behind a UDP link (VILLASnode binary format).

API::

    generate_icd(rig, pattern="{actuator}.{signal}") -> Icd      # interface control document
    load_icd(path, rig) -> Icd, write_icd(icd, path)             # checked against the rig
    Frame(types), encode(...), decode(...)                      # villas.binary codec (codec.py)
    LinkServer(icd, runtime, bind, peer), serve(rig, icd, ...)  # the server on the rt executive
    Peer(icd, server, bind)                                     # the peer side, for Python users
    FlightPlayer(manoeuvre, rig, icd), fly(peer, player, s)     # the virtual flight peer
    MANOEUVRES, get_manoeuvre(name)                             # scripted flights
    run_demo(duration_s, report_dir)                            # ironbird demo

Command line (``register(subparsers)`` in ``ironbird.link.cli``): ``ironbird icd``, ``serve``,
``peer``, ``demo``.  Documentation: docs/link.md.
"""

from ironbird.link.codec import Frame, FrameError, Header, decode, encode, unpack_header
from ironbird.link.icd import Icd, IcdSignal, LinkSettings, generate_icd, load_icd, write_icd
from ironbird.link.manoeuvres import MANOEUVRES, FaultEvent, Manoeuvre, get_manoeuvre
from ironbird.link.peer import FlightPlayer, Peer, fly
from ironbird.link.server import LinkServer, serve


def run_demo(*args, **kwargs):
    from ironbird.link.demo import run_demo as _run

    return _run(*args, **kwargs)


__all__ = [
    "MANOEUVRES",
    "FaultEvent",
    "FlightPlayer",
    "Frame",
    "FrameError",
    "Header",
    "Icd",
    "IcdSignal",
    "LinkServer",
    "LinkSettings",
    "Manoeuvre",
    "Peer",
    "decode",
    "encode",
    "fly",
    "generate_icd",
    "get_manoeuvre",
    "load_icd",
    "run_demo",
    "serve",
    "unpack_header",
    "write_icd",
]
