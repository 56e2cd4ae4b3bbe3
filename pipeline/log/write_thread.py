"""The log's writes on a thread of their own, in the order they were asked for.

The recorder hands each chunk's worth of buffered instants (and every other write after the
log's start) to `WriteThread.submit`; one thread encodes, compresses and writes them, one at a
time, in submission order, so the file is the same, record for record, as written in line. The
master's compiled loop releases the GIL while it runs a chunk of instants, and zstd and file
writes release it too: on a machine with a free core the recording runs beside the loop instead
of after it. Backpressure: at most `depth` writes wait (a killed run loses at most those, beside
the chunk being filled). The first write that fails stops the rest; the error is raised on the
caller's thread at its next submit, call or close, as a write in line would have raised it.
"""
from __future__ import annotations

import queue
import threading
from typing import Any, Callable

DEPTH = 4  # writes waiting at most: about 4 x 0.15 s of a 7-joint robot at 1 kHz


class WriteThread:
    """One writer thread; `submit` (in order, not waited for), `call` (waited for, its result
    returned), `close` (every write done; the first error raised)."""

    def __init__(self, depth: int = DEPTH):
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="mocosim-log-writes", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if self.error is None:  # after a failed write, the rest are dropped
                    fn, args = item
                    try:
                        fn(*args)
                    except BaseException as exc:  # handed to the caller's thread
                        self.error = exc
            finally:
                self._queue.task_done()

    def _raise(self) -> None:
        if self.error is not None:
            raise self.error

    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run fn(*args) on the writer thread after every write submitted before."""
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("the log's writer thread is closed")
        self._queue.put((fn, args))

    def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        """fn(*args) once every write submitted before is done (here: the writer thread waits)."""
        self._queue.join()
        self._raise()
        return fn(*args)

    def close(self) -> None:
        """Wait for every write submitted and stop the thread; raise the first write's error."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._raise()
