"""Fault injection for rehearsing ``slflc fly``: floods of datagrams that appear to come from the
autopilot's own address. On Linux as root a raw socket writes UDP datagrams with any source
address and port, which is what a flood from a misbehaving bridge or a spoofing attacker looks
like to the runtime; loopback only.
"""

from __future__ import annotations

import os
import socket
import struct
import time

import numpy as np

from pymavlink.dialects.v20 import common as mavlink


def raw_sockets_available() -> bool:
    if os.name != "posix" or os.geteuid() != 0:
        return False
    try:
        socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW).close()
        return True
    except OSError:
        return False


def _udp_datagram(source: tuple[str, int], target: tuple[str, int], payload: bytes) -> bytes:
    """An IPv4 header (the kernel fills the checksum and id) and a UDP header (checksum 0)."""
    length = 20 + 8 + len(payload)
    ip = struct.pack("!BBHHHBBH4s4s", 0x45, 0, length, 0, 0, 64, socket.IPPROTO_UDP, 0,
                     socket.inet_aton(source[0]), socket.inet_aton(target[0]))
    udp = struct.pack("!HHHH", source[1], target[1], 8 + len(payload), 0)
    return ip + udp + payload


def payloads(kind: str, count: int, seed: int = 1) -> list[bytes]:
    """'garbage': random bytes; 'foreign': valid frames from system 42; 'mixed': both."""
    rng = np.random.default_rng(seed)
    mav = mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
    out = []
    for i in range(count):
        if kind == "garbage" or (kind == "mixed" and i % 2 == 0):
            out.append(rng.bytes(int(rng.integers(1, 280))))
        else:
            out.append(mav.local_position_ned_encode(i, 50.0, 50.0, -50.0, 0, 0, 0).pack(mav))
    return out


def flood(source: tuple[str, int], target: tuple[str, int], rate_hz: float, duration: float,
          kind: str = "mixed") -> int:
    """Send datagrams spoofed from `source` to `target` at about `rate_hz` for `duration` s;
    returns how many were sent."""
    packets = [_udp_datagram(source, target, p) for p in payloads(kind, 512)]
    sock = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
    sent = 0
    start = time.monotonic()
    try:
        while (now := time.monotonic()) - start < duration:
            due = int((now - start) * rate_hz) - sent
            for _ in range(max(0, min(due, 2000))):
                try:
                    sock.sendto(packets[sent % len(packets)], (target[0], 0))
                except OSError:
                    pass
                sent += 1
            time.sleep(0.001)
    finally:
        sock.close()
    return sent
