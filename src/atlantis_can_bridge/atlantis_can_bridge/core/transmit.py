"""What the bridge sends, counted: the rolling counter of each frame, frames sent and failed, the last CRC.

:meth:`Transmitter.send_counted` gives frame `name` the next value of its
rolling counter ((last + 1) mod 256, advanced whether or not the frame goes
out, as the receivers expect a step per attempt), builds it, keeps its counter
and CRC-8 (:mod:`.command_frames`; -1 for a frame without one) and hands it to
`send(name, frame_id, data) -> bool` (the bus session's). A frame that cannot
be built is counted as `<name>_build` and given to `on_build_error(exc,
where)`; a send that fails is counted under `name`. One thread sends (the
node's executor); the diagnostics read the counts from it too.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from .command_frames import sent_checksum
from .diagnostics import TxRecord

__all__ = ["Transmitter", "FrameBuilder", "COUNTER_MODULUS"]

COUNTER_MODULUS = 256
"""The rolling counters are one byte."""

FrameBuilder = Callable[[int], tuple[int, bytes]]
"""counter -> (frame id, data) of one frame."""


class Transmitter:
    """Counters and counts of the frames sent through `send`; build errors go to `on_build_error` (module docstring)."""

    def __init__(self, *, send: Callable[[str, int, bytes], bool],
                 on_build_error: Callable[[Exception, str], None]) -> None:
        self.send, self.on_build_error = send, on_build_error
        self.counters: Counter[str] = Counter()  # the last rolling counter given, per frame name
        self.last: dict[str, tuple[int, int]] = {}  # frame name -> (counter, checksum) of the last one built
        self.frames: Counter[str] = Counter()
        self.failures: Counter[str] = Counter()

    def send_counted(self, name: str, build: FrameBuilder) -> bool:
        """Build frame `name` with the next value of its rolling counter and send it; False when it did not go out.

        Any exception in building is counted and reported; a send that fails is counted."""
        counter = (self.counters[name] + 1) % COUNTER_MODULUS
        self.counters[name] = counter
        try:
            frame_id, data = build(counter)
        except Exception as exc:  # noqa: BLE001 (a frame that cannot be built is not sent, and said)
            self.failures[f"{name}_build"] += 1
            self.on_build_error(exc, f"building {name}")
            return False
        checksum = sent_checksum(name, data)
        self.last[name] = (counter, -1 if checksum is None else checksum)
        if not self.send(name, frame_id, data):
            self.failures[name] += 1
            return False
        self.frames[name] += 1
        return True

    def record(self, name: str) -> TxRecord:
        """Frame `name`'s counts and the counter and CRC of the last one built (-1: none yet)."""
        return TxRecord(self.frames[name], self.failures[name], *self.last.get(name, (-1, -1)))

    @property
    def sent_total(self) -> int:
        return sum(self.frames.values())

    @property
    def failed_total(self) -> int:
        return sum(self.failures.values())
