"""Spinning an rclpy executor on a background thread without it dying of one bad callback.

`Executor.spin()` ends for good the first time `spin_once` raises, and it raises whatever a
callback raised, including rclpy's `InvalidHandle` ("cannot use Destroyable because destruction
was requested") when a test destroys a subscription or client while a wait set still holds
it: measured with a 2 kHz publisher and one create/destroy of a subscription every 20 ms on a
4-thread MultiThreadedExecutor, `spin()` died after 131 cycles. A spin thread that swallowed
that exception left its rclpy node deaf for the rest of the session: every later call timed out
(one e2e series run: 24 tests failed after test_action destroyed its subscriptions). Here
the thread spins on, and records what it caught, for the failure messages."""
from __future__ import annotations

import sys
import threading


class Spinner:
    """Spins `executor` on a daemon thread until `stop()` or the context shuts down."""

    def __init__(self, executor, context, name: str = "e2e"):
        self.executor, self.context, self.name = executor, context, name
        self.errors: list[str] = []
        self._stopping = threading.Event()
        self.thread = threading.Thread(target=self._run, name=f"spin-{name}", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stopping.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as e:  # noqa: BLE001 - see the module doc
                if self._stopping.is_set() or not self.context.ok():
                    break
                self.errors.append(repr(e))
                sys.stderr.write(f"[e2e] {self.name} executor: {e!r} (spinning on)\n")

    def alive(self) -> bool:
        return self.thread.is_alive()

    def describe(self) -> str:
        """For assertion messages: is the thread spinning, and what did it catch."""
        state = "spinning" if self.alive() else "NOT spinning"
        return f"{self.name} executor {state}; {len(self.errors)} callback errors caught {self.errors[-3:]}"

    def stop(self) -> None:
        self._stopping.set()
