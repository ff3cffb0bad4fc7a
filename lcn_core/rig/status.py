"""Something the rig is doing, to wait on: a motor's move, a queued rig command, or several of
them at once. ``a & b`` is a status done when both are (as ophyd's statuses compose), so a wait
for two axes is one ``(x & y).wait(timeout)`` with one deadline, not a hand-written loop.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from concurrent.futures import CancelledError, Future
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any

from lcn_core.rig.errors import RigCancelled, RigTimeout


class Status(ABC):
    @property
    @abstractmethod
    def done(self) -> bool: ...

    @abstractmethod
    def wait(self, timeout: float | None = None) -> Any:
        """The result once done, or the error it ended with; RigTimeout after ``timeout`` s."""

    def __and__(self, other: Status) -> AllOf:
        return AllOf(self, other)


class AllOf(Status):
    """Done when every part is; ``wait`` gives their results in order (the first error raises)."""

    def __init__(self, *parts: Status) -> None:
        self.parts: tuple[Status, ...] = tuple(
            p for part in parts for p in (part.parts if isinstance(part, AllOf) else (part,))
        )

    @property
    def done(self) -> bool:
        return all(part.done for part in self.parts)

    def wait(self, timeout: float | None = None) -> tuple[Any, ...]:
        deadline = None if timeout is None else time.monotonic() + timeout
        results = []
        for part in self.parts:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            results.append(part.wait(left))
        return tuple(results)


class RigStatus(Status):
    """A rig command queued or running; one that a stop, e-stop or disarm cancelled raises
    :class:`RigCancelled` naming which."""

    def __init__(self, name: str, future: Future, cancelled_by: Callable[[], str] | None = None) -> None:
        self.name, self.future = name, future
        self._cancelled_by = cancelled_by or (lambda: "a stop")

    @property
    def done(self) -> bool:
        return self.future.done()

    def wait(self, timeout: float | None = 30.0) -> Any:
        try:
            return self.future.result(timeout)
        except CancelledError:
            raise RigCancelled(f"{self.name} was cancelled by {self._cancelled_by()}") from None
        except FutureTimeout:
            raise RigTimeout(f"{self.name} did not finish within {timeout:g} s") from None

    @classmethod
    def completed(cls, name: str, value: Any = None) -> RigStatus:
        """A command that finished as it was given (disarm, stop, e-stop act at once)."""
        future: Future = Future()
        future.set_result(value)
        return cls(name, future)
