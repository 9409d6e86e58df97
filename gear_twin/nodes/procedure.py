"""A procedure run from a node's timer: a generator that yields what it waits for.

The ``optimizer`` node conducts an experiment as one generator. Each ``yield`` hands the
driver a wait and suspends the procedure until the wait is satisfied; the value sent back
is the wait's result:

* :class:`Call` — a service call, issued as soon as the service is ready; the result is
  the response (a refused ``set_parameters_atomically`` throws :class:`StepFailed`);
* :class:`Until` — ``poll()`` returning something other than None; the result is that;
* a :class:`threading.Thread` — its end (the result is None).

A wait not satisfied within ``timeout_s`` (wall time since it was yielded) is thrown back
into the procedure as :class:`StepFailed`. :meth:`Procedure.tick`, called from a timer,
resumes the procedure as often as its waits are already satisfied (a burst of statuses is
consumed in one tick). Nothing here blocks the executor.
"""
from __future__ import annotations

import threading
import time
from typing import Any
from collections.abc import Callable, Generator

from rclpy.parameter import Parameter
from rclpy.task import Future

from rcl_interfaces.srv import SetParametersAtomically

from gear_twin.core.rig import StepFailed

#: most resumptions of the procedure in one tick
MAX_RESUMES_PER_TICK = 100000


class Call:
    """Wait for a service call (issued as soon as the service is ready)."""

    def __init__(self, client, request, what: str, refusal: str = '') -> None:
        self.client, self.request, self.what = client, request, what
        self.refusal = refusal
        self.future: Future | None = None

    @classmethod
    def set_parameters(cls, client, what: str, refusal: str, **values: Any) -> Call:
        """``~/set_parameters_atomically`` of another node with ``values``; if refused,
        :class:`StepFailed` (``<refusal> refused: <reason>``)."""
        req = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return cls(client, req, what, refusal)


class Until:
    """Wait until ``poll()`` returns something other than None."""

    def __init__(self, poll: Callable[[], Any], what: str) -> None:
        self.poll, self.what = poll, what


class Procedure:
    """Drives one generator (see the module); ``on_error(message)`` is called when the
    procedure raises (a bug or an unexpected answer), which ends it."""

    def __init__(self, procedure: Generator, on_error: Callable[[str], None],
                 timeout_s: Callable[[], float]) -> None:
        self._proc: Generator | None = procedure
        self._on_error = on_error
        self._timeout_s = timeout_s
        self._wait: Any = None
        self._since = 0.0
        self._advance(None)

    @property
    def running(self) -> bool:
        return self._proc is not None

    def _advance(self, value: Any, error: BaseException | None = None) -> None:
        """Resume the procedure with ``value`` (or throw ``error`` into it)."""
        try:
            self._wait = self._proc.throw(error) if error is not None else \
                self._proc.send(value)
            self._since = time.monotonic()
        except StopIteration:
            self._proc = None
            self._wait = None
        except Exception as exc:  # a bug or an unexpected answer: end the procedure
            self._proc = None
            self._wait = None
            self._on_error(f'{type(exc).__name__}: {exc}')

    def tick(self) -> None:
        for _ in range(MAX_RESUMES_PER_TICK):
            if not self._step_once():
                return

    def _step_once(self) -> bool:
        """Try to resume the procedure once; True if it advanced."""
        w = self._wait
        if self._proc is None or w is None:
            return False
        timeout = float(self._timeout_s())
        late = time.monotonic() - self._since > timeout
        if isinstance(w, Call):
            if w.future is None:
                if w.client.service_is_ready():
                    w.future = w.client.call_async(w.request)
                elif late:
                    self._advance(None, StepFailed(f'{w.what}: service not available'))
                return False
            if w.future.done():
                res = w.future.result()
                if w.refusal and not res.result.successful:
                    self._advance(None, StepFailed(f'{w.refusal} refused: '
                                                   f'{res.result.reason}'))
                else:
                    self._advance(res)
                return True
            if late:
                self._advance(None, StepFailed(f'{w.what}: no answer in {timeout:g} s'))
            return False
        if isinstance(w, Until):
            value = w.poll()
            if value is not None:
                self._advance(value)
                return True
            if late:
                self._advance(None, StepFailed(f'{w.what}: nothing in {timeout:g} s'))
            return False
        if isinstance(w, threading.Thread) and not w.is_alive():
            self._advance(None)
            return True
        return False
