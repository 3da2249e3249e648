"""A computation kept current off the caller's thread (pure Python, no rclpy).

The node uses it for the complex eigenmodes: a bearing change *submits* the
new shaft and returns at once; a worker thread solves (17) for the newest
submission only (a burst of changes coalesces to the last one), then hands
the result to ``on_result``.  A service that must answer with the modes of
the current parameters waits for ``ready(generation)`` without holding the
executor (see ``ShaftNode._srv_eigen``).
"""
from __future__ import annotations

import threading
from typing import Any, Callable


class LatestJob:
    """Run ``fn(arg)`` in a background thread for the newest submitted arg.

    Shared between threads, all under ``_cond``: ``_pending`` (the newest
    submission not yet started), ``_submitted`` and ``_finished`` (generation
    numbers), ``_result``.  ``fn`` itself runs without the lock.
    """

    def __init__(self, fn: Callable[[Any], Any],
                 on_result: Callable[[int, Any, BaseException | None], None] | None = None,
                 on_ready: Callable[[], None] | None = None, name: str = "latest-job"):
        """``on_result(generation, value, exception)`` runs on the worker
        before the result counts as ready; ``on_ready()`` just after."""
        self._fn = fn
        self._on_result = on_result
        self._on_ready = on_ready
        self._cond = threading.Condition()
        self._pending = None          # (generation, arg)
        self._submitted = 0
        self._finished = 0
        self._result: tuple[Any, BaseException | None] = (None, None)
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, arg) -> int:
        """Queue ``arg`` (replacing any submission not yet started); returns
        its generation number."""
        with self._cond:
            self._submitted += 1
            self._pending = (self._submitted, arg)
            self._cond.notify_all()
            return self._submitted

    @property
    def generation(self) -> int:
        """The newest submission's generation."""
        with self._cond:
            return self._submitted

    def ready(self, generation: int) -> bool:
        """True once a result for ``generation`` or a newer one is in."""
        with self._cond:
            return self._finished >= generation

    def wait(self, generation: int, timeout: float | None = None) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self._finished >= generation or self._closed, timeout)

    def result(self):
        """(value, exception) of the newest finished run."""
        with self._cond:
            return self._result

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)

    def _run(self):
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._pending is not None or self._closed)
                if self._closed:
                    return
                gen, arg = self._pending
                self._pending = None
            try:
                value, err = self._fn(arg), None
            except Exception as e:   # the caller decides what a failure means
                value, err = None, e
            if self._on_result is not None:
                self._on_result(gen, value, err)
            with self._cond:
                self._finished = gen
                self._result = (value, err)
                self._cond.notify_all()
            if self._on_ready is not None:
                self._on_ready()
