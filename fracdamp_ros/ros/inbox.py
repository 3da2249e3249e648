"""The plant's input topics, taken by the simulation thread itself.

Why not the executor: a spin of rclpy's executor over the shaft node (about
twenty entities: its services, the parameter services, the timer, the
subscriptions) costs ~0.9 ms of Python per wake-up, so a 1 kHz command
stream alone took most of a core, and the executor thread then fought the
simulation thread for the interpreter; answers reached the plant several
milliseconds late.  Here the input subscriptions belong to the node (they
are in its graph: ``ros2 node info``, ``ros2 topic info``), but to a
callback group that no executor runs (:class:`OwnThread`), and the
simulation thread waits on them with a wait set of its own: one wait for
its next tick *and* the next input, the way ``rclpy.wait_for_message``
waits on a subscription.  An input is handled between two steps, in the
thread that steps, so the plant's state needs no hand-over.

The messages are taken as CDR bytes: the handlers read them directly
(``ros.messages``) and the recording keeps them as they crossed the wire.
"""
from __future__ import annotations

from collections.abc import Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.event_handler import SubscriptionEventCallbacks

from . import rclpy_private


class OwnThread(CallbackGroup):
    """A callback group that no executor runs: its entities are served by
    the thread that owns them (an executor leaves out every entity whose
    group says it cannot execute)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _never(_msg):               # the executor never calls it (OwnThread)
    raise AssertionError("an OwnThread subscription was executed by an executor")


class Inbox:
    """Subscriptions of ``node`` served by one thread through :meth:`wait`.

    ``subscribe(msg_type, topic, qos, handler)``: ``handler(raw, info)``
    gets the CDR bytes and the middleware's message info (a dict with
    ``source_timestamp``, ns).  :meth:`wake` (any thread) ends a wait early.
    Not thread-safe otherwise: only the owning thread calls :meth:`wait`.
    """

    # at most this many messages of one topic per wait: a flood cannot keep
    # the owner from its next step (the rest stay queued in the middleware)
    MAX_TAKE = 500

    def __init__(self, node):
        self._node = node
        self.group = OwnThread()
        self._subs: list = []          # (subscription, handler)
        self._events: list = []        # the subscriptions' event handlers (message lost, incompatible QoS)
        self._guard = node.create_guard_condition(lambda: None, callback_group=self.group)
        self._ws = None

    def subscribe(self, msg_type, topic: str, qos, handler: Callable[[bytes, dict], None],
                  lost: Callable[[int], None] | None = None) -> str:
        """Subscribe; returns the resolved topic name (remapping included).
        ``lost(n)`` is told when the middleware reports n samples of the
        topic lost (a sender's queue that dropped them before they arrived)."""
        events = SubscriptionEventCallbacks(message_lost=(lambda info: lost(info.total_count_change)) if lost else None)
        sub = self._node.create_subscription(msg_type, topic, _never, qos, callback_group=self.group, raw=True,
                                             event_callbacks=events)
        self._subs.append((sub, handler))
        self._events += rclpy_private.subscription_events(sub)   # served here too: no executor runs this group
        self._ws = None
        return sub.topic_name

    def destroy(self) -> None:
        """Take the subscriptions and the guard condition off the node."""
        self.release()
        for sub, _h in self._subs:
            self._node.destroy_subscription(sub)
        self._events = []
        self._node.destroy_guard_condition(self._guard)
        self._subs = []

    def release(self) -> None:
        """Destroy the wait set, once its owner has stopped waiting on it:
        it must not outlive the subscriptions it refers to, which the node
        destroys (rclpy's executors make a wait set per wait for this)."""
        if self._ws is not None:
            rclpy_private.release_wait_set(self._ws)
            self._ws = None

    def wake(self) -> None:
        """End the owner's current (or next) wait at once."""
        self._guard.trigger()

    def wait(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` (≤ 0: just look) for an input or a wake,
        then hand every input waiting to its handler; returns how many."""
        if self._ws is None:
            self._ws = rclpy_private.wait_set(len(self._subs), 1, self._node.context, len(self._events))
        ws = self._ws
        rclpy_private.fill_wait_set(ws, [sub for sub, _h in self._subs], self._guard, self._events)
        ws.wait(max(0, int(timeout_s * 1e9)))        # releases the interpreter while it waits
        rclpy_private.serve_events(ws, self._events)
        handlers = {id(sub): h for sub, h in self._subs}
        taken = 0
        for sub in rclpy_private.ready_subscriptions(ws, [sub for sub, _h in self._subs]):
            taken += self._drain(sub, handlers[id(sub)])
        return taken

    def _drain(self, sub, handler) -> int:
        n = 0
        while n < self.MAX_TAKE:
            got = rclpy_private.take_raw(sub)
            if got is None:
                break
            n += 1
            handler(got[0], got[1])
        return n
