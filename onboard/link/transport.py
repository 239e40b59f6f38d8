"""Datagram transports for the MAVLink link: UDP sockets and an in-memory bus for tests.

A transport moves opaque datagrams; it knows nothing of MAVLink. Errors on send are counted in
``stats`` and logged (never raised into the service loop, never silently swallowed).
"""

from __future__ import annotations

import logging
import socket
import sys
import threading
from collections import deque
from typing import Protocol

from onboard.errors import LinkError

log = logging.getLogger(__name__)

_LINUX_SO_RCVBUFFORCE = 33  # beyond net.core.rmem_max, with CAP_NET_ADMIN

Addr = tuple[str, int]

#: Peers a UdpTransport remembers; the oldest is forgotten beyond this.
MAX_PEERS = 16
_MAX_DATAGRAM = 65535


class Transport(Protocol):
    """Send and receive whole datagrams. ``addr=None`` on send: the default destination(s)."""

    def send(self, data: bytes, addr: Addr | None = None) -> None: ...

    def recv(self, timeout_s: float) -> tuple[bytes, Addr] | None: ...

    def recv_many(self, max_n: int) -> list[tuple[bytes, Addr]]:
        """Up to ``max_n`` datagrams that wait, without waiting: ``recv(0.0)`` until None."""
        ...

    def close(self) -> None: ...


def _log_error(stats: dict[str, int], key: str, what: str, exc: OSError) -> None:
    stats[key] += 1
    n = stats[key]
    # 1, 2, 4, 8, ...: every problem is visible, a broken link does not flood the log.
    if n & (n - 1) == 0:
        log.warning("%s failed (%d so far): %s", what, n, exc)


class UdpTransport:
    """UDP socket. ``bind`` is the local address (None: any interface, ephemeral port), ``remote``
    the fixed destination (None: reply to the peers seen, see ``send``).

    ``rcvbuf_bytes`` is asked for as SO_RCVBUF (unpaced bursts overflow the default buffer); the
    kernel may grant less (Linux: net.core.rmem_max), ``rcvbuf_granted_bytes`` says what it gave.
    """

    def __init__(
        self,
        bind: Addr | None,
        remote: Addr | None,
        rcvbuf_bytes: int = 8 * 1024 * 1024,
    ) -> None:
        self.remote = remote
        self.peers: set[Addr] = set()
        self._peer_order: deque[Addr] = deque()
        self.last_peer: Addr | None = None
        self.stats: dict[str, int] = dict.fromkeys(
            ("sent", "received", "send_errors", "recv_errors", "no_destination"), 0
        )
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._set_rcvbuf(rcvbuf_bytes)
            self._sock.bind(bind if bind is not None else ("0.0.0.0", 0))
        except OSError as exc:
            self._sock.close()
            raise LinkError(f"cannot open UDP socket on {bind}: {exc}") from exc
        self._closed = False
        self._timeout_s: float | None = None  # the socket's: None blocks (Python's default)

    def _set_rcvbuf(self, nbytes: int) -> None:
        # Python's socket module has no SO_RCVBUFFORCE; Linux's is 33 (asm-generic/socket.h)
        force = getattr(socket, "SO_RCVBUFFORCE", _LINUX_SO_RCVBUFFORCE if sys.platform == "linux"
                        else None)  # fmt: skip
        if force is not None:
            try:  # beyond rmem_max, needs CAP_NET_ADMIN
                self._sock.setsockopt(socket.SOL_SOCKET, force, nbytes)
            except OSError:
                self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)
        else:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, nbytes)
        self.rcvbuf_granted_bytes = int(self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))
        # Linux reports twice the size asked for (the kernel's bookkeeping share)
        usable = self.rcvbuf_granted_bytes // 2 if sys.platform == "linux" else self.rcvbuf_granted_bytes
        if usable < nbytes:
            log.warning(
                "UDP receive buffer: asked %d bytes, got %d (raise net.core.rmem_max)",
                nbytes, self.rcvbuf_granted_bytes,
            )  # fmt: skip

    @property
    def local_addr(self) -> Addr:
        host, port = self._sock.getsockname()[:2]
        return (str(host), int(port))

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        """Send to ``addr``; with None to ``remote`` if set, else to every known peer."""
        if self._closed:
            raise LinkError("send on a closed UDP transport")
        if addr is not None:
            targets: list[Addr] = [addr]
        elif self.remote is not None:
            targets = [self.remote]
        else:
            targets = list(self._peer_order)
        if not targets:
            self.stats["no_destination"] += 1
            return
        for target in targets:
            try:
                self._sock.sendto(data, target)
            except OSError as exc:
                _log_error(self.stats, "send_errors", f"UDP send to {target}", exc)
            else:
                self.stats["sent"] += 1

    def recv(self, timeout_s: float) -> tuple[bytes, Addr] | None:
        """One datagram and its sender, or None after ``timeout_s`` (s) without one."""
        if timeout_s != self._timeout_s:  # settimeout is a system call: only on a change
            if self._closed:
                raise LinkError("recv on a closed UDP transport")
            self._sock.settimeout(max(0.0, timeout_s))
            self._timeout_s = timeout_s
        try:
            data, raw_addr = self._sock.recvfrom(_MAX_DATAGRAM)
        except (TimeoutError, BlockingIOError):  # timeout_s == 0 makes the socket non-blocking
            return None
        except OSError as exc:  # e.g. ICMP port unreachable reported on Linux
            if self._closed:
                raise LinkError("recv on a closed UDP transport") from exc
            _log_error(self.stats, "recv_errors", "UDP receive", exc)
            return None
        self.stats["received"] += 1
        peer = self.last_peer
        if peer is None or raw_addr != peer:
            peer = (str(raw_addr[0]), int(raw_addr[1]))
            self._remember(peer)
        return data, peer

    def recv_many(self, max_n: int) -> list[tuple[bytes, Addr]]:
        """Up to ``max_n`` datagrams that wait, without waiting, as :meth:`recv` (0.0) would
        return them one by one; one call for a loop iteration's datagrams, not one each."""
        if self._timeout_s != 0.0:  # as recv: settimeout only on a change
            if self._closed:
                raise LinkError("recv on a closed UDP transport")
            self._sock.settimeout(0.0)
            self._timeout_s = 0.0
        out: list[tuple[bytes, Addr]] = []
        recvfrom, append = self._sock.recvfrom, out.append
        peer = self.last_peer
        try:
            while len(out) < max_n:
                data, raw_addr = recvfrom(_MAX_DATAGRAM)
                if peer is None or raw_addr != peer:
                    peer = (str(raw_addr[0]), int(raw_addr[1]))
                    self._remember(peer)
                append((data, peer))
        except (TimeoutError, BlockingIOError):
            pass
        except OSError as exc:
            if self._closed:
                raise LinkError("recv on a closed UDP transport") from exc
            _log_error(self.stats, "recv_errors", "UDP receive", exc)
        self.stats["received"] += len(out)
        return out

    def _remember(self, addr: Addr) -> None:
        self.last_peer = addr
        if addr in self.peers:
            return
        self.peers.add(addr)
        self._peer_order.append(addr)
        if len(self._peer_order) > MAX_PEERS:
            self.peers.discard(self._peer_order.popleft())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()

    def __enter__(self) -> UdpTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemoryBus:
    """An in-memory broadcast medium (like python-can's virtual bus): a datagram sent on one
    endpoint reaches every other endpoint (or only ``addr``). Thread-safe; each endpoint's queue
    holds at most ``queue_len`` datagrams, beyond that new ones are dropped and counted.
    """

    def __init__(self, queue_len: int = 65536) -> None:
        self.queue_len = queue_len
        self._lock = threading.Lock()
        self._endpoints: dict[Addr, MemoryTransport] = {}
        self._next_port = 1
        self.dropped = 0

    def endpoint(self, name: str) -> MemoryTransport:
        """A new endpoint; its address is ``(name, n)`` with n unique on this bus."""
        with self._lock:
            addr = (name, self._next_port)
            self._next_port += 1
            ep = MemoryTransport(self, addr)
            self._endpoints[addr] = ep
        return ep

    def _deliver(self, src: Addr, data: bytes, addr: Addr | None) -> int:
        with self._lock:
            if addr is not None:
                targets = [self._endpoints[addr]] if addr in self._endpoints else []
            else:
                targets = [ep for a, ep in self._endpoints.items() if a != src]
        delivered = 0
        for ep in targets:
            if ep._put(data, src):
                delivered += 1
            else:
                with self._lock:
                    self.dropped += 1
        return delivered

    def _remove(self, addr: Addr) -> None:
        with self._lock:
            self._endpoints.pop(addr, None)


class MemoryTransport:
    """One endpoint of a ``MemoryBus`` (a Transport)."""

    def __init__(self, bus: MemoryBus, addr: Addr) -> None:
        self.bus = bus
        self.addr = addr
        self.stats: dict[str, int] = dict.fromkeys(
            ("sent", "received", "dropped", "no_destination"), 0
        )
        self._queue: deque[tuple[bytes, Addr]] = deque()
        self._cond = threading.Condition()
        self._closed = False

    def _put(self, data: bytes, src: Addr) -> bool:
        with self._cond:
            if self._closed or len(self._queue) >= self.bus.queue_len:
                self.stats["dropped"] += 1
                return False
            self._queue.append((bytes(data), src))
            self._cond.notify()
            return True

    def send(self, data: bytes, addr: Addr | None = None) -> None:
        if self._closed:
            raise LinkError(f"send on closed memory endpoint {self.addr}")
        if self.bus._deliver(self.addr, data, addr) == 0 and addr is not None:
            self.stats["no_destination"] += 1
        self.stats["sent"] += 1

    def recv(self, timeout_s: float) -> tuple[bytes, Addr] | None:
        with self._cond:
            if self._closed:
                raise LinkError(f"recv on closed memory endpoint {self.addr}")
            if not self._queue:
                self._cond.wait_for(lambda: bool(self._queue) or self._closed, max(0.0, timeout_s))
            if not self._queue:
                return None
            item = self._queue.popleft()
        self.stats["received"] += 1
        return item

    def recv_many(self, max_n: int) -> list[tuple[bytes, Addr]]:
        """Up to ``max_n`` datagrams that wait, without waiting (as :meth:`recv` (0.0) one by one)."""
        with self._cond:
            if self._closed:
                raise LinkError(f"recv on closed memory endpoint {self.addr}")
            q = self._queue
            out = [q.popleft() for _ in range(min(max_n, len(q)))]
        self.stats["received"] += len(out)
        return out

    def pending(self) -> int:
        """Datagrams waiting in this endpoint's queue."""
        with self._cond:
            return len(self._queue)

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._queue.clear()
            self._cond.notify_all()
        self.bus._remove(self.addr)

    def __enter__(self) -> MemoryTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
