"""Transports: UDP on 127.0.0.1 (ephemeral ports) and the in-memory bus."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

from onboard.errors import LinkError
from onboard.link.codec import MavCodec
from onboard.link.transport import MemoryBus, Transport, UdpTransport

LOOP = ("127.0.0.1", 0)


@pytest.fixture
def udp_pair() -> Iterator[tuple[UdpTransport, UdpTransport]]:
    server = UdpTransport(bind=LOOP, remote=None)
    client = UdpTransport(bind=LOOP, remote=server.local_addr)
    yield server, client
    client.close()
    server.close()


def _exchange(a: Transport, b: Transport) -> None:
    """MAVLink frames over any transport, both ways."""
    ca, cb = MavCodec(1, 158), MavCodec(1, 191)
    a.send(ca.encode(ca.mav.heartbeat_encode(18, 8, 0, 0, 4)))
    got = b.recv(2.0)
    assert got is not None
    (msg,) = cb.decode(got[0])
    assert msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 158
    b.send(cb.encode(cb.mav.command_ack_encode(59800, 0)), got[1])
    back = a.recv(2.0)
    assert back is not None
    (ack,) = ca.decode(back[0])
    assert ack.get_type() == "COMMAND_ACK" and ack.command == 59800


def test_udp_round_trip(udp_pair: tuple[UdpTransport, UdpTransport]) -> None:
    server, client = udp_pair
    _exchange(client, server)
    assert server.peers == {client.local_addr}
    assert server.last_peer == client.local_addr


def test_udp_replies_to_all_peers_without_remote(udp_pair: tuple[UdpTransport, UdpTransport]) -> None:
    server, client = udp_pair
    other = UdpTransport(bind=LOOP, remote=server.local_addr)
    try:
        client.send(b"a")
        other.send(b"b")
        assert server.recv(2.0) is not None and server.recv(2.0) is not None
        assert len(server.peers) == 2
        server.send(b"to all")
        assert client.recv(2.0) == (b"to all", server.local_addr)
        assert other.recv(2.0) == (b"to all", server.local_addr)
    finally:
        other.close()


def test_udp_timeout_and_no_destination() -> None:
    with UdpTransport(bind=LOOP, remote=None) as lone:
        assert lone.recv(0.01) is None
        assert lone.recv(0.0) is None
        assert lone.stats["recv_errors"] == 0
        lone.send(b"nobody")
        assert lone.stats["no_destination"] == 1
        assert lone.rcvbuf_granted_bytes > 0


def test_udp_send_errors_counted_not_raised() -> None:
    with UdpTransport(bind=LOOP, remote=None) as t:
        t.send(b"x" * 70_000, ("127.0.0.1", 9))  # larger than any UDP datagram: EMSGSIZE
        t.send(b"x", ("127.0.0.1", 0))  # port 0: invalid destination
        assert t.stats["send_errors"] == 2 and t.stats["sent"] == 0


def test_udp_closed_is_link_error() -> None:
    t = UdpTransport(bind=LOOP, remote=None)
    t.close()
    t.close()  # idempotent
    with pytest.raises(LinkError):
        t.recv(0.0)


def test_udp_bind_in_use_is_link_error() -> None:
    with UdpTransport(bind=LOOP, remote=None) as a:
        with pytest.raises(LinkError, match="cannot open"):
            UdpTransport(bind=a.local_addr, remote=None)


def test_memory_bus_round_trip_and_broadcast() -> None:
    bus = MemoryBus()
    a, b, c = bus.endpoint("board"), bus.endpoint("service"), bus.endpoint("gcs")
    _exchange(a, b)
    assert c.pending() == 1  # saw a's heartbeat, not b's addressed reply
    a.send(b"hi")
    assert b.recv(0.1) == (b"hi", a.addr) and c.pending() == 2
    assert a.recv(0.01) is None  # never its own
    assert a.addr != b.addr


def test_memory_bus_bounded_queue_counts_drops() -> None:
    bus = MemoryBus(queue_len=5)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    for i in range(8):
        a.send(bytes([i]))
    assert b.pending() == 5 and b.stats["dropped"] == 3 and bus.dropped == 3
    assert b.recv(0.0) == (b"\x00", a.addr)


def test_memory_bus_threads() -> None:
    bus = MemoryBus()
    rx = bus.endpoint("rx")
    senders = [bus.endpoint(f"tx{i}") for i in range(4)]

    def blast(ep: Transport) -> None:
        for i in range(500):
            ep.send(i.to_bytes(2, "little"))

    threads = [threading.Thread(target=blast, args=(ep,)) for ep in senders]
    for t in threads:
        t.start()
    got = 0
    while got < 2000 and rx.recv(2.0) is not None:
        got += 1
    for t in threads:
        t.join()
    assert got == 2000


def test_memory_recv_wakes_on_send() -> None:
    bus = MemoryBus()
    a, b = bus.endpoint("a"), bus.endpoint("b")
    timer = threading.Timer(0.05, a.send, args=(b"late",))
    timer.start()
    assert b.recv(5.0) == (b"late", a.addr)
    timer.join()
    b.close()
    a.send(b"after close")  # no receivers left: fine
    with pytest.raises(LinkError):
        b.recv(0.0)


def test_udp_sample_batches_exact(udp_pair: tuple[UdpTransport, UdpTransport]) -> None:
    """A burst of full sample-batch frames over real loopback sockets arrives bit-exact."""
    import numpy as np

    from onboard.link import messages as lm
    from onboard.samples import SampleBatch

    server, client = udp_pair
    tx, rx = MavCodec(1, 158), MavCodec(1, 191)
    rng = np.random.default_rng(1)
    sent = [SampleBatch(i * 11_500, i, 10_000.0, 0.06, rng.integers(-32768, 32768, 115).astype(np.int16))
            for i in range(200)]  # fmt: skip
    for b in sent:
        client.send(tx.encode(lm.batch_to_msg(tx, b)))
    got = []
    while len(got) < len(sent) and (dg := server.recv(2.0)) is not None:
        got += [lm.msg_to_batch(m, 0.0, m.get_srcSystem()) for m in rx.decode(dg[0])]
    assert [b.seq for b in got] == list(range(200))
    assert all(np.array_equal(a.counts, b.counts) for a, b in zip(sent, got, strict=True))
    assert rx.stats["lost_frames"] == 0 and rx.stats["bad_crc"] == 0


def test_udp_recv_many_is_recv_one_by_one(udp_pair: tuple[UdpTransport, UdpTransport]) -> None:
    """recv_many gives what recv(0.0) would, in order, with the senders, without waiting."""
    import time

    server, client = udp_pair
    other = UdpTransport(bind=LOOP, remote=server.local_addr)
    try:
        assert server.recv(0.01) is None  # a timeout set: recv_many must not wait with it
        t0 = time.perf_counter()
        assert server.recv_many(10) == []
        assert time.perf_counter() - t0 < 0.005
        for i in range(5):
            (client if i % 2 == 0 else other).send(bytes([i]))
        time.sleep(0.05)
        first = server.recv_many(3)
        assert first == [(b"\x00", client.local_addr), (b"\x01", other.local_addr),
                         (b"\x02", client.local_addr)]
        assert server.recv_many(10) == [(b"\x03", other.local_addr), (b"\x04", client.local_addr)]
        assert server.recv_many(10) == []
        assert server.stats["received"] == 5 and server.peers == {client.local_addr, other.local_addr}
        assert server.last_peer == client.local_addr
        client.send(b"one")
        assert server.recv(2.0) == (b"one", client.local_addr)  # recv still waits as asked
    finally:
        other.close()
    server.close()
    with pytest.raises(LinkError):
        server.recv_many(1)


def test_memory_recv_many() -> None:
    bus = MemoryBus()
    a, b = bus.endpoint("a"), bus.endpoint("b")
    assert b.recv_many(4) == []
    for i in range(6):
        a.send(bytes([i]))
    assert b.recv_many(4) == [(bytes([i]), a.addr) for i in range(4)]
    assert b.recv_many(4) == [(bytes([i]), a.addr) for i in (4, 5)]
    assert b.stats["received"] == 6 and b.pending() == 0
    b.close()
    with pytest.raises(LinkError):
        b.recv_many(1)


def test_the_receive_buffer_is_forced_beyond_rmem_max_where_permitted() -> None:
    """With CAP_NET_ADMIN (root) Linux grants SO_RCVBUFFORCE beyond net.core.rmem_max: the 8 MB
    asked for, which a scheduling stall of the service at a few M samples/s needs."""
    import os
    import sys

    if sys.platform != "linux" or os.geteuid() != 0:
        pytest.skip("forcing the buffer needs Linux and CAP_NET_ADMIN")
    rmem_max = int(open("/proc/sys/net/core/rmem_max").read())
    asked = max(8 * 1024 * 1024, 2 * rmem_max)
    t = UdpTransport(("127.0.0.1", 0), None, rcvbuf_bytes=asked)
    try:
        assert t.rcvbuf_granted_bytes // 2 >= asked > rmem_max
    finally:
        t.close()
