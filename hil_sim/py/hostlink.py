"""How the host reaches the emulated bus: any python-can bus, or an emulated slcan adapter.

``HostLink`` is the simulator's side of the host connection: ``publish`` hands
frames the host would receive from the bus (with the bus time of their end of
transmission as timestamp), ``receive`` takes what the host sent.

* ``PipeLink`` (in one process, the default of acceldrive.sim.harness): the
  host gets a ``PipeBus``, a python-can bus (``can.BusABC``: send, recv,
  iteration, filters) whose other end is the simulator. The simulator hands
  over a whole cycle's frames under one lock and one wake-up. Reason: with
  python-can ``virtual`` every frame is a separate queue put that wakes the
  host thread, and the two threads then trade the GIL once per frame
  (measured 0.3 ms per frame on this machine, 5x slower than real time for
  the 10-DOF biped); the pipe makes that one hand-over per cycle.
* ``PythonCanLink``: the simulator holds its own python-can bus on the same
  channel as the host (``virtual`` in one process; or ``udp_multicast``,
  which echoes a bus's own frames back, so the link drops the echoes of what
  it sent, in order).
* ``SlcanAdapter``: the simulator plays a USB serial CAN adapter (Lawicel
  slcan ASCII, with the CANable 2.0 FD extensions ``d``/``b``/``Y``) on a
  pseudo-terminal. A separate host process opens ``link.port`` with python-can
  ``interface="slcan"`` exactly as it would open /dev/ttyACM0. Close the client
  before the adapter (NOTES.md: the client raises an I/O error otherwise).
  Commands understood: S0-S8 (nominal rate), Y2/Y5 (FD data rate), O, L, C,
  V, N, F, Z; frames t/T/d/b; anything else answers BEL (slcan's error) and
  is counted in ``bad_lines``.
"""

from __future__ import annotations

import collections
import errno
import os
import select
import threading
import time
from typing import Any, Protocol

import can
from can.bus import CanProtocol

CAN_FD_DLC = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
SLCAN_BITRATES = {"S0": 10_000, "S1": 20_000, "S2": 50_000, "S3": 100_000, "S4": 125_000, "S5": 250_000,
                  "S6": 500_000, "S7": 800_000, "S8": 1_000_000}
SLCAN_DATA_BITRATES = {"Y2": 2_000_000, "Y5": 5_000_000}


class HostLink(Protocol):
    def publish(self, msgs: list[can.Message]) -> None: ...

    def receive(self, timeout_s: float) -> can.Message | None: ...

    def close(self) -> None: ...


class _Pipe:
    """One direction of an in-process frame pipe."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.frames: collections.deque[can.Message] = collections.deque()
        self.closed = False

    def put(self, msgs: list[can.Message]) -> None:
        with self.cond:
            self.frames.extend(msgs)
            self.cond.notify()

    def get(self, timeout_s: float | None) -> can.Message | None:
        with self.cond:
            if not self.frames:
                if timeout_s is None:
                    while not self.frames and not self.closed:
                        self.cond.wait()
                else:
                    deadline = time.monotonic() + timeout_s
                    while not self.frames and not self.closed:
                        remaining = deadline - time.monotonic()
                        if remaining <= 0 or not self.cond.wait(remaining):
                            break
            return self.frames.popleft() if self.frames else None


class PipeBus(can.BusABC):
    """The host's end of an in-process pipe to the simulator: a python-can bus like any other."""

    def __init__(self, rx: _Pipe, tx: _Pipe, channel: str = "acceldrive-sim", **kwargs: Any) -> None:
        self._rx, self._tx = rx, tx
        self.channel_info = f"acceldrive simulator pipe {channel}"
        super().__init__(channel=channel, **kwargs)
        self._can_protocol = CanProtocol.CAN_FD

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._tx.closed:
            raise can.CanOperationError("the simulator end of the pipe is closed")
        self._tx.put([can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                                  is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                                  data=bytes(msg.data), is_fd=msg.is_fd, bitrate_switch=msg.bitrate_switch,
                                  dlc=msg.dlc)])

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self._rx.get(timeout), False

    def recv_pending(self) -> list[can.Message]:
        """Every frame waiting now, in order, without blocking (``recv(0)`` until None, under one lock);
        the bus filters apply as in ``recv``. Not python-can API: a host checks for it (MiniHost does)."""
        with self._rx.cond:
            frames = list(self._rx.frames)
            self._rx.frames.clear()
        if self._filters is None:
            return frames
        return [m for m in frames if self._matches_filters(m)]

    def shutdown(self) -> None:
        self._tx.closed = True
        with self._tx.cond:
            self._tx.cond.notify_all()
        super().shutdown()


class PipeLink:
    """The simulator's end of an in-process pipe; ``host_bus()`` is the host's end."""

    def __init__(self, channel: str = "acceldrive-sim") -> None:
        self._to_host = _Pipe()
        self._from_host = _Pipe()
        self.channel = channel

    def host_bus(self) -> PipeBus:
        return PipeBus(self._to_host, self._from_host, self.channel)

    def publish(self, msgs: list[can.Message]) -> None:
        self._to_host.put(msgs)

    def receive(self, timeout_s: float) -> can.Message | None:
        return self._from_host.get(timeout_s)

    def close(self) -> None:
        self._to_host.closed = True
        with self._to_host.cond:
            self._to_host.cond.notify_all()


class PythonCanLink:
    """The simulator's end of a python-can bus shared with the host."""

    def __init__(self, bus: can.BusABC, drop_own_echo: bool = False) -> None:
        self.bus = bus
        self.drop_own_echo = drop_own_echo
        self._echo: collections.deque[tuple[int, bytes]] = collections.deque()
        self.echoes_dropped = 0

    @classmethod
    def virtual(cls, channel: str) -> "PythonCanLink":
        return cls(can.Bus(interface="virtual", channel=channel, preserve_timestamps=True,
                           receive_own_messages=False))

    @classmethod
    def udp_multicast(cls, group: str = "239.74.163.2", port: int = 43113, fd: bool = True) -> "PythonCanLink":
        return cls(can.Bus(interface="udp_multicast", channel=group, port=port, fd=fd), drop_own_echo=True)

    def publish(self, msgs: list[can.Message]) -> None:
        for m in msgs:
            self.bus.send(m)
            if self.drop_own_echo:
                self._echo.append((m.arbitration_id, bytes(m.data)))

    def receive(self, timeout_s: float) -> can.Message | None:
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = max(0.0, deadline - time.monotonic())
            msg = self.bus.recv(remaining)
            if msg is None:
                return None
            if self._echo and (msg.arbitration_id, bytes(msg.data)) == self._echo[0]:
                self._echo.popleft()
                self.echoes_dropped += 1
                if remaining <= 0:
                    return None
                continue
            return msg

    def close(self) -> None:
        self.bus.shutdown()


class SlcanAdapter:
    """An emulated slcan USB-CAN adapter on a pseudo-terminal."""

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        os.set_blocking(self._master, False)
        import tty
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._buf = bytearray()
        self._rx: collections.deque[can.Message] = collections.deque()
        self.is_open = False
        self.bitrate: int | None = None
        self.data_bitrate: int | None = None
        self.bad_lines = 0
        self.frames_from_host = 0
        self.frames_to_host = 0
        self.dropped_while_closed = 0

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self._master], [], 0.1)

    def publish(self, msgs: list[can.Message]) -> None:
        if not self.is_open:
            self.dropped_while_closed += len(msgs)
            return
        out = bytearray()
        for m in msgs:
            if m.is_fd:
                code = CAN_FD_DLC.index(len(m.data)) if len(m.data) in CAN_FD_DLC else None
                if code is None:
                    raise ValueError(f"FD frame length {len(m.data)} is not a DLC size")
                out += f"{'b' if m.bitrate_switch else 'd'}{m.arbitration_id:03X}{code:X}".encode()
            else:
                out += f"t{m.arbitration_id:03X}{len(m.data):d}".encode()
            out += m.data.hex().upper().encode() + b"\r"
        self.frames_to_host += len(msgs)
        self._write(bytes(out))

    def _pump(self, timeout_s: float) -> None:
        r, _, _ = select.select([self._master], [], [], timeout_s)
        if not r:
            return
        try:
            chunk = os.read(self._master, 65536)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EIO):
                return
            raise
        self._buf += chunk
        while True:
            idx = self._buf.find(b"\r")
            if idx < 0:
                break
            line = bytes(self._buf[:idx]).decode("ascii", "replace")
            del self._buf[:idx + 1]
            self._line(line)

    def _line(self, line: str) -> None:
        ok, err = b"\r", b"\a"
        if not line:
            return
        c = line[0]
        try:
            if c in "tdb":
                can_id = int(line[1:4], 16)
                code = int(line[4], 16)
                n = code if c == "t" else CAN_FD_DLC[code]
                if c == "t" and n > 8:
                    raise ValueError("classic DLC > 8")
                data = bytes.fromhex(line[5:5 + 2 * n])
                if len(data) != n:
                    raise ValueError("short data")
                if not self.is_open:
                    self._write(err)
                    return
                self._rx.append(can.Message(arbitration_id=can_id, data=data, is_extended_id=False,
                                            is_fd=c != "t", bitrate_switch=c == "b"))
                self.frames_from_host += 1
                return
            if line in SLCAN_BITRATES:
                self.bitrate = SLCAN_BITRATES[line]
            elif line in SLCAN_DATA_BITRATES or line == "Y0":
                self.data_bitrate = SLCAN_DATA_BITRATES.get(line)
            elif c in "OL":
                self.is_open = True
            elif c == "C":
                self.is_open = False
            elif c == "V":
                self._write(b"V1013\r")
                return
            elif c == "N":
                self._write(b"NAD01\r")
                return
            elif c == "F":
                self._write(b"F00\r")
                return
            elif c == "Z":
                pass
            else:
                raise ValueError("unknown command")
            self._write(ok)
        except (ValueError, IndexError):
            self.bad_lines += 1
            self._write(err)

    def wait_open(self, timeout_s: float) -> bool:
        """Serve adapter commands until the host opens the channel ('O'); frames stay queued."""
        deadline = time.monotonic() + timeout_s
        while not self.is_open and time.monotonic() < deadline:
            self._pump(0.05)
        return self.is_open

    def wait_closed(self, timeout_s: float) -> bool:
        """Serve until the host closes the channel ('C'); frames it still sends are dropped."""
        deadline = time.monotonic() + timeout_s
        while self.is_open and time.monotonic() < deadline:
            self._pump(0.05)
            self._rx.clear()
        return not self.is_open

    def receive(self, timeout_s: float) -> can.Message | None:
        if not self._rx:
            deadline = time.monotonic() + timeout_s
            while not self._rx:
                remaining = deadline - time.monotonic()
                self._pump(max(0.0, remaining))
                if remaining <= 0:
                    break
        return self._rx.popleft() if self._rx else None

    def close(self) -> None:
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
