"""The rig's commands, one at a time and in order on a worker thread of their own, and their
cancellation: what makes "nothing moves or fires after a stop has returned" true.

Stop, e-stop and disarm call :meth:`CommandQueue.cancel`, which bumps a generation under the gate
lock. A queued command whose generation is stale never runs (its caller gets
:class:`RigCancelled` naming what cancelled it); the running one may act on the hardware only
through :meth:`CommandQueue.gated` (under the same lock, so a cancel cannot slip in between the
check and the act), and its waits go through :meth:`CommandQueue.pause`, which a cancel cuts short.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar

from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigCancelled, RigError, RigRefused
from lcn_core.rig.status import RigStatus

Result = TypeVar("Result")
REASONS_KEPT = 20  # cancel reasons remembered, for commands that learn late why they were cancelled


class CommandQueue:
    def __init__(self, name: str, on_fault: Callable[[RigError], None]) -> None:
        """``on_fault``: called with a hardware error that ended a command (not one a cancel caused)."""
        self.on_fault = on_fault
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"{name}-commands")
        self._gate = threading.Lock()
        self._generation = 0
        self._reasons: dict[int, str] = {}
        self._pending: set[Future] = set()
        self._running_generation = -1
        self._aborted = threading.Event()  # set while the running command is being cancelled

    @property
    def pending(self) -> int:
        """Commands running or queued."""
        return len(self._pending)

    def submit(
        self, name: str, action: Callable[[], Any], unless: Callable[[], bool] | None = None
    ) -> RigStatus:
        """Queue ``action``. ``unless``: a stop of the caller's own (a closed loop's stop event),
        checked under the gate when queued and when started, so a command queued by a thread that
        has not yet seen a stop is cancelled by it all the same (the stop sets its event before it
        cancels the queue)."""
        with self._gate:
            generation = self._generation
            if unless is not None and unless():
                raise RigCancelled(f"{name} was cancelled by {self._reasons.get(generation, 'a stop')}")

        def cancelled_by() -> str:
            return self._reasons.get(generation + 1, "a stop")

        def run() -> Any:
            with self._gate:
                if generation != self._generation or (unless is not None and unless()):
                    raise RigCancelled(f"{name} was cancelled by {cancelled_by()}")
                self._running_generation = generation
                self._aborted.clear()
            try:
                return action()
            except (RigRefused, ConfigError):
                raise
            except RigError as error:
                if generation != self._generation:  # the stop that cancelled it ended the move early
                    raise RigCancelled(f"{name} was cancelled by {cancelled_by()}") from None
                self.on_fault(error)
                raise
            finally:
                self._running_generation = -1

        future = self._executor.submit(run)
        with self._gate:
            self._pending.add(future)
        future.add_done_callback(self._forget)
        return RigStatus(name, future, cancelled_by)

    def _forget(self, future: Future) -> None:
        with self._gate:
            self._pending.discard(future)

    def cancel(self, reason: str) -> int:
        """Cancel every queued command and abort the running one; returns how many were queued.
        After this returns, no command of before moves an axis or turns the laser on."""
        with self._gate:
            self._generation += 1
            self._reasons[self._generation] = reason
            self._reasons.pop(self._generation - REASONS_KEPT, None)
            self._aborted.set()
            pending = list(self._pending)
        return sum(future.cancel() for future in pending)

    def gated(self, act: Callable[[], Result]) -> Result:
        """Run ``act`` (a move, a home, laser on) only if the running command was not cancelled."""
        with self._gate:
            if self._running_generation != self._generation:
                raise RigCancelled(f"cancelled by {self._reasons.get(self._generation, 'a stop')}")
            return act()

    def pause(self, seconds: float) -> None:
        """Sleep that a cancel cuts short (it then raises RigCancelled)."""
        if self._aborted.wait(seconds):
            raise RigCancelled(f"cancelled by {self._reasons.get(self._generation, 'a stop')}")

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)
