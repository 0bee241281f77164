"""IPv6 and dual stack: the server and the peer on ``[::1]``, on ``[::]`` with an IPv4 peer and with
an IPv6 peer (IPv4-mapped addresses normalised), and the combinations that cannot work refused at
start with an error naming both options.  Frame by frame on a virtual clock (no executive)."""

import select
import socket

import numpy as np
import pytest

from ironbird.cli import main
from ironbird.errors import InputError
from ironbird.link import codec as C
from ironbird.link import formats as FM
from ironbird.link import icd as I
from ironbird.link.peer import Peer
from ironbird.link.server import LinkServer, open_socket, peer_address
from ironbird.rt.rig import load_rig
from ironbird.rt.timebase import VirtualClock


def _has_ipv6_loopback() -> bool:
    try:
        s = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
        s.bind(("::1", 0))
        s.close()
        return True
    except OSError:
        return False


pytestmark = pytest.mark.skipif(not _has_ipv6_loopback(), reason="this machine has no IPv6 loopback (::1)")


@pytest.fixture(scope="module")
def single():
    rig = load_rig("single")
    return rig, I.generate_icd(rig)


def _wait(sock):
    r, _, _ = select.select([sock], [], [], 30.0)  # an event; the bound only stops a hang
    assert r, "no datagram within 30 s"


def _exchange(srv, peer_sock, dest, icd, frames=20):
    """The peer sends a frame, the server takes it and answers, ``frames`` times; returns the
    peer's decoded outputs of the last answer."""
    tx = FM.Codec(FM.BINARY, icd.input_types)
    rx = FM.Codec(FM.BINARY, icd.output_types)
    vals = np.zeros(len(icd.inputs))
    for k in range(frames):
        peer_sock.sendto(tx.encode_bytes([(k, 0, 0, vals)]), dest)
        _wait(srv.sock)
        srv.frame_once(k)
        _wait(peer_sock)
        n = peer_sock.recv_into(rx.view)
        assert rx.decode(n) == (C.OK, 1)
    return rx.vals[0]


def _check(srv, icd, out, frames=20):
    st = srv.stats()
    assert st["received"] == st["applied"] == frames
    assert st["foreign"] == st["malformed"] == st["send_errors"] == 0
    assert st["sent"] == frames
    assert out[icd.find("outputs", I.LINK, "received")] == frames
    assert out[icd.find("outputs", I.LINK, "state")] == I.STATE_OK


def test_ipv6_loopback_server_and_peer(single):
    rig, icd = single
    p = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
    p.bind(("::1", 0))
    srv = LinkServer(icd, rig.build(), ("::1", 0), p.getsockname()[:2], clock=VirtualClock())
    try:
        assert srv.peer == ("::1", p.getsockname()[1]) and srv.stats()["bind"].startswith("[::1]:")
        _check(srv, icd, _exchange(srv, p, srv.bind, icd))
    finally:
        srv.close()
        p.close()


def test_dual_stack_bind_with_an_ipv4_peer(single):
    """`serve --bind [::]:P --peer 127.0.0.1:Q`: the peer's frames arrive from ::ffff:127.0.0.1,
    are its own (not foreign), and the outputs reach it over IPv4."""
    rig, icd = single
    p = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    p.bind(("127.0.0.1", 0))
    srv = LinkServer(icd, rig.build(), ("::", 0), p.getsockname(), clock=VirtualClock())
    try:
        assert srv.peer == ("::ffff:127.0.0.1", p.getsockname()[1])
        assert srv.stats()["peer"] == f"[::ffff:127.0.0.1]:{p.getsockname()[1]}"
        _check(srv, icd, _exchange(srv, p, ("127.0.0.1", srv.bind[1]), icd))
        # another IPv4 address of the loopback is foreign, as are IPv6 senders
        f4 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        f4.bind(("127.0.0.2", 0))
        f6 = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
        f6.bind(("::1", 0))
        d = FM.Codec(FM.BINARY, icd.input_types).encode_bytes([(99, 0, 0, np.zeros(len(icd.inputs)))])
        f4.sendto(d, ("127.0.0.1", srv.bind[1]))
        f6.sendto(d, ("::1", srv.bind[1]))
        while srv.stats()["datagrams"] < 22:
            _wait(srv.sock)
            srv.rx(100)
        assert srv.stats()["foreign"] == 2 and srv.stats()["received"] == 20
        f4.close()
        f6.close()
    finally:
        srv.close()
        p.close()


def test_dual_stack_bind_with_an_ipv6_peer(single):
    rig, icd = single
    p = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
    p.bind(("::1", 0))
    srv = LinkServer(
        icd, rig.build(), ("::", 0), ("0:0:0:0:0:0:0:1", p.getsockname()[1]), clock=VirtualClock()
    )
    try:
        assert srv.peer == ("::1", p.getsockname()[1])  # written as the kernel writes it
        _check(srv, icd, _exchange(srv, p, ("::1", srv.bind[1]), icd))
    finally:
        srv.close()
        p.close()


def test_an_ipv4_mapped_peer_of_an_ipv4_socket_is_unmapped(single):
    rig, icd = single
    p = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    p.bind(("127.0.0.1", 0))
    srv = LinkServer(
        icd, rig.build(), ("127.0.0.1", 0), ("::ffff:127.0.0.1", p.getsockname()[1]), clock=VirtualClock()
    )
    try:
        assert srv.peer == ("127.0.0.1", p.getsockname()[1])
        _check(srv, icd, _exchange(srv, p, srv.bind, icd))
    finally:
        srv.close()
        p.close()


def test_combinations_that_cannot_work_are_refused_at_start(single, capsys):
    rig, icd = single
    with pytest.raises(
        InputError, match=r"--peer: address: an IPv4 peer cannot reach a socket bound to the IPv6"
    ):
        LinkServer(icd, rig.build(), ("::1", 0), ("127.0.0.1", 5000), clock=VirtualClock())
    with pytest.raises(
        InputError, match=r"an IPv6 peer cannot reach a socket bound to the IPv4 .*--bind \[::\]"
    ):
        LinkServer(icd, rig.build(), ("127.0.0.1", 0), ("::1", 5000), clock=VirtualClock())
    s = open_socket(("127.0.0.1", 0))
    with pytest.raises(InputError, match="--server: address"):
        peer_address(s, ("::1", 1), "--server")
    s.close()
    # the command line: exit 2 and the message, before any frame
    assert main(["serve", "--rig", "single", "--bind", "[::1]:0", "--peer", "127.0.0.1:12001"]) == 2
    err = capsys.readouterr().err
    assert (
        "an IPv4 peer cannot reach a socket bound to the IPv6 address [::1]" in err and "--bind [::]:" in err
    )


def test_peer_on_a_dual_stack_socket_talks_to_an_ipv4_server(single):
    _rig, icd = single
    srv_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv_sock.bind(("127.0.0.1", 0))
    peer = Peer(icd, server=srv_sock.getsockname(), bind=("::", 0), clock=VirtualClock())
    try:
        assert peer.server == ("::ffff:127.0.0.1", srv_sock.getsockname()[1])
        peer.send()
        _wait(srv_sock)
        data, addr = srv_sock.recvfrom(65536)
        assert addr[1] == peer.bind[1] and FM.decode_samples(FM.BINARY, data, icd.input_types)[0][0] == 0
        out = FM.Codec(FM.BINARY, icd.output_types).encode_bytes([(0, 0, 0, np.zeros(len(icd.outputs)))])
        srv_sock.sendto(out, addr)
        _wait(peer.sock)
        assert peer.poll() == 1 and peer.counts["foreign"] == 0
    finally:
        peer.close()
        srv_sock.close()
