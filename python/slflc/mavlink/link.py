"""A MAVLink link that survives a hostile network: UDP (listen or send) or serial.

Garbage bytes are skipped by pymavlink's robust parser (each datagram parsed on its own); on UDP the peer is the first address that
sends a valid message from the expected system, and datagrams from any other address are counted
and dropped, so a stray sender can neither hijack the replies nor crash the runtime.
"""

from __future__ import annotations

import select
import socket
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

MAV = mavlink


@dataclass
class LinkCounters:
    received: int = 0
    bad_data: int = 0
    foreign_system: int = 0
    foreign_address: int = 0
    sent: int = 0


def parse_url(url: str) -> tuple[str, str, int | str]:
    """'udpin:HOST:PORT', 'udpout:HOST:PORT' or 'serial:DEVICE[:BAUD]'."""
    kind, _, rest = url.partition(":")
    if kind in ("udpin", "udpout"):
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"connection: expected {kind}:HOST:PORT (got {url!r})")
        return kind, host, int(port)
    if kind == "serial":
        device, _, baud = rest.partition(":")
        if not device:
            raise ValueError(f"connection: expected serial:DEVICE[:BAUD] (got {url!r})")
        return kind, device, int(baud or 57600)
    raise ValueError(f"connection: must start with udpin:, udpout: or serial: (got {url!r})")


class Link:
    def __init__(self, url: str, source_system: int, source_component: int,
                 peer_system: int | None = None):
        self.kind, host, port = parse_url(url)
        self.mav = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.peer_system = peer_system
        self.counters = LinkCounters()
        self.peer: tuple[str, int] | None = None
        self._serial = None
        if self.kind == "serial":
            from pymavlink import mavutil

            self._serial = mavutil.mavlink_connection(host, baud=port, source_system=source_system,
                                                      source_component=source_component)
            self.sock = None
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.setblocking(False)
            if self.kind == "udpin":
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((host, port))
            else:
                self.sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
                self.peer = (host, port)

    def close(self) -> None:
        if self.sock:
            self.sock.close()
        if self._serial:
            self._serial.close()

    def send(self, msg) -> None:
        buf = msg.pack(self.mav)
        if self._serial is not None:
            self._serial.write(buf)
        elif self.peer is not None:
            try:
                self.sock.sendto(buf, self.peer)
            except OSError:
                return
        else:
            return
        self.counters.sent += 1

    def poll(self, timeout: float = 0.0) -> list:
        """Every valid message that arrived (waiting at most ``timeout`` s for the first)."""
        if self._serial is not None:
            return self._poll_serial(timeout)
        out = []
        deadline = time.monotonic() + timeout
        while True:
            wait = max(0.0, deadline - time.monotonic()) if not out else 0.0
            ready, _, _ = select.select([self.sock], [], [], wait)
            if not ready:
                return out
            try:
                data, address = self.sock.recvfrom(65535)
            except (BlockingIOError, ConnectionRefusedError, OSError):
                return out
            if self.peer is not None and address != self.peer and self.kind == "udpin":
                self.counters.foreign_address += 1
                continue
            for msg in self._parse(data):
                if self.peer is None and self.kind == "udpin":
                    self.peer = address  # the first valid sender of the expected system
                out.append(msg)

    def _reset_parser(self) -> None:
        """Forget any partial frame: a UDP datagram holds whole frames, so a garbage datagram
        must not swallow the valid one after it."""
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        self.mav.have_prefix_error = False

    def _parse(self, data: bytes) -> list:
        self._reset_parser()
        try:
            messages = self.mav.parse_buffer(data) or []
        except Exception:  # a malformed frame must never end the flight
            self.counters.bad_data += 1
            return []
        good = []
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.counters.bad_data += 1
                continue
            if self.peer_system is not None and msg.get_srcSystem() != self.peer_system:
                self.counters.foreign_system += 1
                continue
            self.counters.received += 1
            good.append(msg)
        return good

    def _poll_serial(self, timeout: float) -> list:
        out = []
        msg = self._serial.recv_match(blocking=timeout > 0, timeout=timeout)
        while msg is not None:
            if msg.get_type() == "BAD_DATA":
                self.counters.bad_data += 1
            elif self.peer_system is not None and msg.get_srcSystem() != self.peer_system:
                self.counters.foreign_system += 1
            else:
                self.counters.received += 1
                out.append(msg)
            msg = self._serial.recv_match(blocking=False)
        return out
