"""Run a coroutine safely from a test; a live WebSocket's messages."""

import asyncio
import json
import threading
import time


def run_async(coro):
    """``asyncio.run`` on a thread of its own: safe even when another test (Playwright's sync
    API) has left an event loop running in the main thread."""
    out = {}

    def target():
        try:
            out["value"] = asyncio.run(coro)
        except BaseException as exc:  # re-raised in the caller
            out["error"] = exc

    t = threading.Thread(target=target)
    t.start()
    t.join()
    if "error" in out:
        raise out["error"]
    return out.get("value")


async def wait_until(predicate, timeout_s: float, poll_s: float = 0.05) -> bool:
    """Poll ``predicate()`` on the running loop until it is true (True) or ``timeout_s``
    passes (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        await asyncio.sleep(poll_s)
    return False


async def live_messages(url: str, seconds: float, send: tuple[dict, ...] = ()) -> list[dict]:
    """Every message (decoded JSON) a live WebSocket ``url`` sends for ``seconds`` after
    it connected and sent ``send``."""
    import websockets

    out: list[dict] = []
    async with websockets.connect(url) as ws:
        for msg in send:
            await ws.send(json.dumps(msg))
        t0 = time.time()
        while time.time() - t0 < seconds:
            try:
                out.append(json.loads(await asyncio.wait_for(ws.recv(), timeout=1)))
            except TimeoutError:
                continue
    return out
