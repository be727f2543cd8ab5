"""Live fan-out: one publisher, any number of viewers; a slow viewer never slows the others.

Each viewer has a small bounded queue; when it is full the oldest message is dropped
(and counted) so acquisition never waits on a network socket.
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass, field


@dataclass(eq=False)
class Viewer:
    """One subscriber: its queue and how many messages it missed."""

    queue: asyncio.Queue = field(default_factory=lambda: asyncio.Queue(maxsize=64))
    dropped: int = 0

    def offer(self, message: str) -> None:
        while True:
            try:
                self.queue.put_nowait(message)
                return
            except asyncio.QueueFull:
                try:
                    self.queue.get_nowait()
                    self.dropped += 1
                except asyncio.QueueEmpty:  # pragma: no cover - raced with the consumer
                    pass


class Hub:
    """Fan-out of messages (dicts with a ``type``, queued as JSON text) to viewers; call from
    the event loop."""

    def __init__(self, queue_size: int = 64):
        self.queue_size = queue_size
        self._viewers: set[Viewer] = set()

    def subscribe(self) -> Viewer:
        v = Viewer(asyncio.Queue(maxsize=self.queue_size))
        self._viewers.add(v)
        return v

    def unsubscribe(self, viewer: Viewer) -> None:
        self._viewers.discard(viewer)

    @property
    def n_viewers(self) -> int:
        return len(self._viewers)

    def publish(self, message: dict) -> None:
        """Serialise once, then offer the same JSON text to every viewer."""
        if self._viewers:
            self.publish_text(json.dumps(message, separators=(",", ":")))

    def publish_text(self, text: str) -> None:
        """Offer an already serialised message to every viewer."""
        for v in list(self._viewers):
            v.offer(text)
