"""The only use of rclpy's private API in the package, and why.

* A wait set of our own, and taking a message as CDR bytes from it
  (``ros.inbox``): the simulation thread waits for its next tick *and* the
  next input in one wait, and reads the bytes itself (~5 µs, where rclpy's
  deserialiser builds an object of ~90 µs).  rclpy's public API offers
  waiting only through an executor (~0.9 ms of Python per wake-up) or
  ``wait_for_message`` (one subscription, a deserialised message).
* A node's parameter overrides before they are declared (``ros.parameters``):
  to accept an integer where a double is meant in a parameter file (ROS's
  own declaration refuses it) and to name an unknown key before starting.
  rclpy keeps them in ``Node._parameter_overrides`` and has no getter.

:func:`check` (run by test_rclpy_private.py) fails loudly, naming what is
gone, if an rclpy release changes any of these.
"""
from __future__ import annotations

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


def wait_set(n_subscriptions: int, n_guards: int, context, n_events: int = 0):
    """A wait set for subscriptions, guard conditions and events of ``context``."""
    return _rclpy.WaitSet(n_subscriptions, n_guards, 0, 0, 0, n_events, context.handle)


def take_raw(subscription):
    """(CDR bytes, message info dict) of the next message, or None."""
    return subscription.handle.take_message(subscription.msg_type, True)


def parameter_overrides(node) -> dict:
    """The node's overrides (name -> rclpy Parameter), changeable before declaration."""
    return node._parameter_overrides


def check() -> None:
    """Raise RuntimeError naming every private piece this module relies on that is gone."""
    from rclpy.node import Node
    missing = [name for name, ok in (
        ("rclpy_implementation.WaitSet", hasattr(_rclpy, "WaitSet")),
        ("WaitSet.add_subscription", hasattr(getattr(_rclpy, "WaitSet", None), "add_subscription")),
        ("WaitSet.get_ready_entities", hasattr(getattr(_rclpy, "WaitSet", None), "get_ready_entities")),
        ("Subscription handle take_message", hasattr(getattr(_rclpy, "Subscription", None), "take_message")),
        ("Node._parameter_overrides", "_parameter_overrides" in Node.__init__.__code__.co_names),
    ) if not ok]
    if missing:
        raise RuntimeError(f"rclpy changed its private API that fracdamp_ros.ros.rclpy_private uses: {missing}")
