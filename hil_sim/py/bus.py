"""Emulated CAN bus: arbitration by identifier and transmission time per frame.

Model (one bus segment, all nodes see every frame):

* Every node (the host adapter, each drive) owns a transmit queue of
  ``tx_queue_frames`` frames; a frame submitted to a full queue is dropped and
  counted (``dropped_tx_full``), as a controller whose buffers are full refuses
  a frame.
* Each node offers one frame to arbitration: with ``tx_order = "priority"`` (the
  default) a drive or sensor board offers its lowest identifier, as the FDCAN's
  Tx queue mode does (the stm32g4 port configures it: a drive's feedback never
  waits behind its own heartbeat); ``"fifo"`` offers its oldest frame (Tx FIFO
  mode). The host adapter and nodes in ``fifo_nodes`` always send in order.
* When the bus is idle, the offered frames whose submission time has come
  contend; the lowest identifier wins (ISO 11898-1 bitwise
  arbitration; ties cannot happen on a correct bus and are broken by node
  order). The winner occupies the bus for its bit count (canbits) times the bit
  time; the next arbitration starts when it ends (the intermission is counted
  in the frame).
* A frame is delivered to every other node at the end of its transmission;
  delivery time minus submission time is its latency (queueing plus
  arbitration losses plus its own bit time), so an overloaded bus shows up as
  late frames.
* Time is integer nanoseconds; the model advances in windows
  (``advance(t_end_ns)``), a frame may start in one window and end in a later
  one.
* Event-driven: ``wake_ns`` is the earliest window end at which ``advance``
  can do anything (a frame start strictly before it, or a frame end or delayed
  hand-over at or before it). A caller may skip ``advance(t_end_ns)`` for every
  ``t_end_ns < wake_ns``: the skipped calls would change nothing, so skipping
  gives the same frames at the same times.

Fault hooks (``FrameFaults``) act on delivery: a lost frame is sent on the wire
(its bus time is spent) and received by nobody; a delayed frame is handed over
later; a duplicated frame is handed over twice.
"""

from __future__ import annotations

import collections
import enum
from dataclasses import dataclass, field
from typing import Callable

import can

from acceldrive.sim.canbits import Stuffing, bit_time_ns, fd_actual_bits, frame_bits


_NEVER = 1 << 62
TX_ORDERS = ("priority", "fifo")


class BusMode(enum.Enum):
    """Frame format on the bus."""

    CLASSIC = "classic"
    FD = "fd"


@dataclass(frozen=True)
class BusConfig:
    mode: BusMode = BusMode.FD
    nominal_bps: int = 1_000_000
    data_bps: int = 5_000_000  # FD data phase; ignored on classic
    stuffing: Stuffing = Stuffing.ACTUAL
    tx_queue_frames: int = 32  # per node
    tx_order: str = "priority"  # what a drive's or board's queue offers: "priority" (lowest id) or "fifo"

    def __post_init__(self) -> None:
        if self.tx_order not in TX_ORDERS:
            raise ValueError(f"tx_order must be one of {list(TX_ORDERS)}, got {self.tx_order!r}")
        bit_time_ns(self.nominal_bps)
        if self.mode is BusMode.FD:
            bit_time_ns(self.data_bps)
        if self.tx_queue_frames < 1:
            raise ValueError("tx_queue_frames must be >= 1")


@dataclass(slots=True)
class Delivery:
    """A frame handed to the receivers."""

    t_ns: int  # end of transmission (plus any injected delay)
    submit_ns: int
    start_ns: int
    src: int  # node index that sent it
    msg: can.Message


@dataclass
class BusStats:
    frames: int = 0
    busy_ns: int = 0
    bits: int = 0
    stuff_bits: int = 0
    dropped_tx_full: int = 0
    lost: int = 0
    duplicated: int = 0
    delayed: int = 0
    max_queue_frames: int = 0
    per_id_frames: collections.Counter = field(default_factory=collections.Counter)


# A fault filter: (delivery) -> list of deliveries to hand over instead (empty = lost).
FrameFilter = Callable[[Delivery], list[Delivery]]


class CanBusModel:
    """Arbitration and timing of one emulated bus."""

    def __init__(self, config: BusConfig, n_nodes: int, fifo_nodes: frozenset[int] = frozenset()) -> None:
        self.config = config
        # nodes whose queue offers its oldest frame (module doc); the others offer their lowest id
        self._fifo = frozenset(range(n_nodes)) if config.tx_order == "fifo" else frozenset(fifo_nodes)
        self._nominal_ns = bit_time_ns(config.nominal_bps)
        self._data_ns = bit_time_ns(config.data_bps) if config.mode is BusMode.FD else self._nominal_ns
        self._queues: list[collections.deque[tuple[int, can.Message]]] = [collections.deque() for _ in range(n_nodes)]
        self._busy_until_ns = 0
        self._in_flight: list[Delivery] = []  # sorted by t_ns
        self._queued = 0  # frames in all transmit queues
        self._busy_nodes: set[int] = set()  # nodes with a frame queued
        self._dur_cache: dict[tuple[int, bytes, bool, bool], int] = {}
        self._delayed: list[Delivery] = []
        self.stats = BusStats()
        self.frame_filter: FrameFilter | None = None
        self._fd = config.mode is BusMode.FD
        self._actual = config.stuffing is Stuffing.ACTUAL
        self.wake_ns = _NEVER  # see the module doc: advance() before this is a no-op

    @property
    def n_nodes(self) -> int:
        return len(self._queues)

    def duration_ns(self, msg: can.Message) -> int:
        """Bus time of ``msg`` as this bus sends it (FD bus: FD format with BRS when msg.is_fd)."""
        fd = self._fd and bool(msg.is_fd)
        brs = fd and bool(msg.bitrate_switch)
        data = msg.data if type(msg.data) is bytes else bytes(msg.data)
        if fd and self._actual:  # the per-frame path: no cache (feedback data changes every frame)
            nb, db = fd_actual_bits(msg.arbitration_id, data, brs)
            return nb * self._nominal_ns + db * self._data_ns
        key = (msg.arbitration_id, data, fd, brs)
        dur = self._dur_cache.get(key)
        if dur is None:
            bits = frame_bits(key[0], key[1], fd=fd, brs=brs, stuffing=self.config.stuffing)
            dur = bits.nominal_bits * self._nominal_ns + bits.data_bits * self._data_ns
            if len(self._dur_cache) > 65536:  # repeated frames (Sync, heartbeats, steady feedback) hit
                self._dur_cache.clear()
            self._dur_cache[key] = dur
        return dur

    def submit(self, node: int, msg: can.Message, t_ns: int) -> bool:
        """Queue ``msg`` from ``node`` at time ``t_ns``; False when the node's queue is full."""
        if msg.is_fd and not self._fd:
            raise ValueError(f"FD frame 0x{msg.arbitration_id:03X} submitted on a classic bus")
        q = self._queues[node]
        if len(q) >= self.config.tx_queue_frames:
            self.stats.dropped_tx_full += 1
            return False
        q.append((t_ns, msg))
        start = self._busy_until_ns if self._busy_until_ns > t_ns else t_ns
        if start + 1 < self.wake_ns:  # it may start at `start`: a window ending after it must run
            self.wake_ns = start + 1
        self._queued += 1
        self._busy_nodes.add(node)
        if len(q) > self.stats.max_queue_frames:
            self.stats.max_queue_frames = len(q)
        return True

    def pending(self) -> int:
        return self._queued + len(self._in_flight) + len(self._delayed)

    def advance(self, t_end_ns: int) -> list[Delivery]:
        """Run the bus up to ``t_end_ns``; return the frames delivered by then, in time order."""
        if self._queued == 0 and not self._delayed and (not self._in_flight or self._in_flight[0].t_ns > t_end_ns):
            self._set_wake()
            return []  # nothing can start or end in this window (the common case between bursts)
        queues = self._queues
        while True:
            start = self._busy_until_ns
            if not self._busy_nodes:
                break
            earliest = min(queues[i][0][0] for i in self._busy_nodes)
            if earliest > start:
                start = earliest
            if start >= t_end_ns:
                break
            winner = -1
            win_k = 0
            best_id = 0x800
            fifo = self._fifo
            for i in self._busy_nodes:
                q = queues[i]
                for k in range(1 if i in fifo else len(q)):
                    t_sub, m = q[k]
                    if t_sub > start:
                        break  # submission times rise along a queue
                    if m.arbitration_id < best_id:
                        best_id, winner, win_k = m.arbitration_id, i, k
            q = queues[winner]
            if win_k:
                submit_ns, msg = q[win_k]
                del q[win_k]
            else:
                submit_ns, msg = q.popleft()
            self._queued -= 1
            if not queues[winner]:
                self._busy_nodes.discard(winner)
            dur = self.duration_ns(msg)
            end = start + dur
            self._busy_until_ns = end
            st = self.stats
            st.frames += 1
            st.busy_ns += dur
            st.per_id_frames[best_id] += 1
            self._in_flight.append(Delivery(end, submit_ns, start, winner, msg))
        flight = self._in_flight
        n_done = 0
        while n_done < len(flight) and flight[n_done].t_ns <= t_end_ns:  # in-flight frames end in order
            n_done += 1
        out = flight[:n_done]
        del flight[:n_done]
        if self.frame_filter is not None and out:
            filtered: list[Delivery] = []
            for d in out:
                result = self.frame_filter(d)
                if not result:
                    self.stats.lost += 1
                if len(result) > 1:
                    self.stats.duplicated += len(result) - 1
                for r in result:
                    if r.t_ns > t_end_ns:
                        self.stats.delayed += 1
                        self._delayed.append(r)
                    else:
                        filtered.append(r)
            out = filtered
        if self._delayed:
            due = [d for d in self._delayed if d.t_ns <= t_end_ns]
            if due:
                self._delayed = [d for d in self._delayed if d.t_ns > t_end_ns]
                out.extend(due)
                out.sort(key=lambda d: d.t_ns)
        self._set_wake()
        return out

    def _set_wake(self) -> None:
        wake = _NEVER
        if self._in_flight:
            wake = self._in_flight[0].t_ns
        for d in self._delayed:
            if d.t_ns < wake:
                wake = d.t_ns
        if self._busy_nodes:
            queues = self._queues
            start = min(queues[i][0][0] for i in self._busy_nodes)
            if start < self._busy_until_ns:
                start = self._busy_until_ns
            if start + 1 < wake:
                wake = start + 1
        self.wake_ns = wake

    def load(self, elapsed_ns: int) -> float:
        """Fraction of ``elapsed_ns`` the bus was busy."""
        return self.stats.busy_ns / elapsed_ns if elapsed_ns > 0 else 0.0
