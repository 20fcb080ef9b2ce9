"""A MAVLink link that survives a hostile network: UDP (listen or send) or serial.

- **Its peer is an autopilot.** Until an autopilot HEARTBEAT arrives (``autopilot`` field not
  INVALID, ``type`` not a ground station or companion computer, from ``peer_system`` when one is
  named), nothing is accepted. That heartbeat's (address, system id, component id) become the
  peer; afterwards only the peer's messages pass. Other addresses, systems and components are
  counted and dropped, so neither a stray sender nor an impostor that speaks first can take over.
  Links that talk to any client (the simulated autopilot) pass ``lock_on_autopilot=False``.
- **Bounded work.** ``poll`` reads at most ``max_datagrams`` datagrams per call, and a datagram
  that cannot be a MAVLink frame, or whose single frame's header names another system, is
  dropped before it is parsed; what is not read waits in the socket for the next call (and the
  kernel drops what overflows its buffer), so no input rate can hold up the caller.
- **Each datagram parsed on its own**, so garbage cannot swallow the next valid frame.
- **Optional MAVLink 2 signing** with a 32-byte key: outgoing frames are signed and unsigned or
  badly signed incoming frames are dropped and counted.
"""

from __future__ import annotations

import select
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from slflc.core.errors import InputError

MAV = mavlink

NOT_AUTOPILOTS = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                  mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_CAMERA, mavlink.MAV_TYPE_ADSB}
SIGNING_EPOCH = 1420070400  # 2015-01-01, the origin of MAVLink 2 signing timestamps (10 us)


@dataclass
class LinkCounters:
    datagrams: int = 0        # read from the socket (or frames from the serial port)
    received: int = 0
    bad_data: int = 0
    foreign_system: int = 0
    foreign_address: int = 0
    before_peer: int = 0      # valid frames that arrived before an autopilot heartbeat
    bad_signature: int = 0
    sent: int = 0


def parse_url(url: str) -> tuple[str, str, int | str]:
    """'udpin:HOST:PORT', 'udpout:HOST:PORT' or 'serial:DEVICE[:BAUD]'. ValueError names the
    option and says what is wrong."""
    kind, _, rest = url.partition(":")
    if kind in ("udpin", "udpout"):
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit():
            raise InputError(f"connection: expected {kind}:HOST:PORT (got {url!r})")
        if not 0 <= int(port) <= 65535 or (kind == "udpout" and int(port) == 0):
            raise InputError(f"connection: port must be in {'1' if kind == 'udpout' else '0'}..65535 "
                             f"(got {port} in {url!r})")
        return kind, host, int(port)
    if kind == "serial":
        device, _, baud = rest.partition(":")
        if not device:
            raise InputError(f"connection: expected serial:DEVICE[:BAUD] (got {url!r})")
        if baud and not (baud.isdigit() and 50 <= int(baud) <= 12_000_000):
            raise InputError(f"connection: baud rate must be a number in 50..12000000 (got {baud!r})")
        return kind, device, int(baud or 57600)
    raise InputError(f"connection: must start with udpin:, udpout: or serial: (got {url!r})")


def read_signing_key(path: str | Path) -> bytes:
    """A MAVLink 2 signing key: a file holding 32 raw bytes or 64 hexadecimal digits."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"signing key: cannot read {path}: {exc.strerror or exc}") from None
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return data
    raise InputError(f"signing key: {path} must hold 32 bytes or 64 hexadecimal digits")


def _resolve(host: str, port: int, url: str) -> tuple[str, int]:
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise InputError(f"connection: cannot resolve host {host!r} in {url!r} "
                         f"({getattr(exc, 'strerror', None) or exc})") from None
    return infos[0][4][0], port


class Link:
    def __init__(self, url: str, source_system: int, source_component: int,
                 peer_system: int | None = None, *, lock_on_autopilot: bool = True,
                 signing_key: bytes | None = None, max_datagrams: int = 64):
        self.url = url
        self.kind, host, port = parse_url(url)
        self.mav = mavlink.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.peer_system = peer_system
        self.peer_component: int | None = None
        self.lock_on_autopilot = lock_on_autopilot
        self.locked = not lock_on_autopilot
        self.max_datagrams = max_datagrams
        self.counters = LinkCounters()
        self.peer: tuple[str, int] | None = None
        self.sock = None
        self._serial = None
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 0
            self.mav.signing.timestamp = int((time.time() - SIGNING_EPOCH) * 1e5)
            # an unsigned frame is refused as unsigned (counted with the bad signatures), not
            # left to the parser as undecodable bytes
            self.mav.signing.allow_unsigned_callback = lambda mav, msg_id: False
        if self.kind == "serial":
            self._open_serial(host, port, source_system, source_component)
            return
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            if self.kind == "udpin":
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind(_resolve(host, port, url))
            else:
                self.peer = _resolve(host, port, url)
                self.sock.bind(("127.0.0.1" if self.peer[0].startswith("127.") else "0.0.0.0", 0))
        except OSError as exc:
            self.sock.close()
            raise InputError(f"connection: cannot open {url!r}: {exc.strerror or exc}") from None

    def _open_serial(self, device: str, baud: int, system: int, component: int) -> None:
        if not Path(device).exists():
            raise InputError(f"connection: serial device {device} does not exist")
        from pymavlink import mavutil

        try:
            self._serial = mavutil.mavlink_connection(device, baud=baud, source_system=system,
                                                      source_component=component)
        except Exception as exc:  # pyserial raises its own types for a device it cannot open
            raise InputError(f"connection: cannot open serial device {device}: {exc}") from None
        self._serial.mav = self.mav  # one parser, with its signing state, for both directions
        self._serial.mav.file = self._serial

    @property
    def local_address(self) -> tuple[str, int] | None:
        return self.sock.getsockname() if self.sock is not None else None

    def close(self) -> None:
        if self.sock:
            self.sock.close()
        if self._serial:
            self._serial.close()

    def send(self, msg) -> None:
        buf = msg.pack(self.mav)
        try:
            if self._serial is not None:
                self._serial.write(buf)
            elif self.peer is not None:
                self.sock.sendto(buf, self.peer)
            else:
                return
        except OSError:
            return
        self.counters.sent += 1

    def poll(self, timeout: float = 0.0, max_datagrams: int | None = None) -> list:
        """The valid messages of at most ``max_datagrams`` datagrams, waiting at most
        ``timeout`` s for the first."""
        budget = self.max_datagrams if max_datagrams is None else max_datagrams
        if self._serial is not None:
            return self._poll_serial(timeout, budget)
        out: list = []
        deadline = time.monotonic() + timeout
        for _ in range(budget):
            try:
                data, address = self.sock.recvfrom(65535)
            except BlockingIOError:
                wait = deadline - time.monotonic()
                if out or wait <= 0 or not select.select([self.sock], [], [], wait)[0]:
                    return out
                continue
            except OSError:
                return out
            self.counters.datagrams += 1
            if self.peer is not None and address != self.peer:
                self.counters.foreign_address += 1
                continue
            if not self._plausible(data):
                continue
            for msg in self._parse(data):
                if self.peer is None:
                    self.peer = address  # the address of the heartbeat that locked the link
                out.append(msg)
        return out

    def _plausible(self, data: bytes) -> bool:
        """A cheap look at a datagram before parsing: the magic byte, and for a datagram that is
        exactly one frame, the sender's system id."""
        if not data or data[0] not in (0xFD, 0xFE):
            self.counters.bad_data += 1
            return False
        if not self.locked or self.peer_system is None:
            return True
        if data[0] == 0xFD and len(data) >= 10:
            signed = data[2] & 0x01
            single = len(data) == 12 + data[1] + (13 if signed else 0)
            system = data[5]
        elif data[0] == 0xFE and len(data) >= 6:
            single = len(data) == 8 + data[1]
            system = data[3]
        else:
            return True
        if single and system != self.peer_system:
            self.counters.foreign_system += 1
            return False
        return True

    def _reset_parser(self) -> None:
        """Forget any partial frame: a UDP datagram holds whole frames."""
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        self.mav.have_prefix_error = False

    def _parse(self, data: bytes) -> list:
        self._reset_parser()
        rejected = self.mav.signing.reject_count + self.mav.signing.badsig_count
        try:
            messages = self.mav.parse_buffer(data) or []
        except Exception:  # a malformed frame must never end the flight
            self.counters.bad_data += 1
            return []
        if self.mav.signing.reject_count + self.mav.signing.badsig_count > rejected:
            self.counters.bad_signature += 1  # the parser's BAD_DATA for it is the same frame
            messages = [msg for msg in messages if msg.get_type() != "BAD_DATA"]
        return [msg for msg in messages if self._admit(msg)]

    def _admit(self, msg) -> bool:
        if msg.get_type() == "BAD_DATA":
            self.counters.bad_data += 1
            return False
        system, component = msg.get_srcSystem(), msg.get_srcComponent()
        if not self.locked:
            if (msg.get_type() == "HEARTBEAT" and msg.autopilot != MAV.MAV_AUTOPILOT_INVALID
                    and msg.type not in NOT_AUTOPILOTS
                    and (self.peer_system is None or system == self.peer_system)):
                self.locked = True
                self.peer_system, self.peer_component = system, component
            else:
                self.counters.before_peer += 1
                return False
        elif self.peer_system is not None and (
                system != self.peer_system
                or (self.peer_component is not None and component != self.peer_component)):
            self.counters.foreign_system += 1
            return False
        self.counters.received += 1
        return True

    def _poll_serial(self, timeout: float, budget: int) -> list:
        out = []
        for i in range(budget):
            wait = timeout if i == 0 else 0.0
            msg = self._serial.recv_match(blocking=wait > 0, timeout=wait)
            if msg is None:
                break
            self.counters.datagrams += 1
            if self._admit(msg):
                out.append(msg)
        return out
