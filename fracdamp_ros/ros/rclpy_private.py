"""The only use of rclpy's private API in the package, and why.

* A wait set of our own, filled with the input subscriptions, a guard
  condition and the subscriptions' event handlers, its ready entities and
  events served by hand, and a message taken as CDR bytes from it
  (``ros.inbox``; every call below: :func:`fill_wait_set`,
  :func:`serve_events`, :func:`ready_subscriptions`,
  :func:`release_wait_set`, :func:`subscription_events`,
  :func:`take_raw`): the simulation thread waits for its next tick *and*
  the next input in one wait, and reads the bytes itself (~5 µs, where
  rclpy's deserialiser builds an object of ~90 µs). rclpy's public API
  offers waiting only through an executor (~0.9 ms of Python per wake-up)
  or ``wait_for_message`` (one subscription, a deserialised message).
* A lifecycle node's change_state service (``ros.lifecycle_node``): rclpy
  7.1.6 lets the ``RCLError`` of a transition that is not valid from the
  present state (activate while unconfigured, configure twice) escape the
  service callback and end the process (ros2/rclpy#1209, fixed upstream
  after these wheels). :func:`guard_change_state` wraps the callback so
  that such a request is answered ``success: false`` and the state stays,
  as a C++ lifecycle node does.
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


def subscription_events(subscription) -> list:
    """The subscription's event handlers (message lost, incompatible QoS),
    which an executor would serve; here the inbox's thread does."""
    return list(subscription.event_handlers)


def fill_wait_set(ws, subscriptions, guard, events) -> None:
    """Clear ``ws`` and add the subscriptions, the guard condition and the
    event handlers (the Waitable interface, as an executor adds them)."""
    ws.clear_entities()
    for sub in subscriptions:
        ws.add_subscription(sub.handle)
    ws.add_guard_condition(guard.handle)
    for ev in events:
        ev.add_to_wait_set(ws)


def serve_events(ws, events) -> None:
    """Hand each ready event's data to its callback (as an executor does)."""
    for ev in events:
        if ev.is_ready(ws):
            data = ev.take_data()
            if data is not None:
                ev.callback(data)


def ready_subscriptions(ws, subscriptions) -> list:
    """The subscriptions of ``subscriptions`` that ``ws`` found ready."""
    ready = ws.get_ready_entities("subscription")
    return [sub for sub in subscriptions if sub.handle.pointer in ready] if ready else []


def release_wait_set(ws) -> None:
    """Let go of a wait set (its entities first)."""
    ws.clear_entities()
    ws.destroy_when_not_in_use()


def parameter_overrides(node) -> dict:
    """The node's overrides (name -> rclpy Parameter), changeable before declaration."""
    return node._parameter_overrides


def guard_change_state(node) -> None:
    """Answer an invalid transition request with success = false (see the module)."""
    srv = node._service_change_state
    inner = srv.callback

    def change_state(req, resp):
        try:
            return inner(req, resp)
        except _rclpy.RCLError as e:
            node.get_logger().warning(f"change_state: transition {req.transition.id} "
                                      f"{req.transition.label!r} refused: {e}")
            resp.success = False
            return resp

    srv.callback = change_state


def check() -> None:
    """Raise RuntimeError naming every private piece this module relies on that is gone."""
    from rclpy.node import Node
    missing = [name for name, ok in (
        ("rclpy_implementation.WaitSet", hasattr(_rclpy, "WaitSet")),
        ("WaitSet.add_subscription", hasattr(getattr(_rclpy, "WaitSet", None), "add_subscription")),
        ("WaitSet.get_ready_entities", hasattr(getattr(_rclpy, "WaitSet", None), "get_ready_entities")),
        ("Subscription handle take_message", hasattr(getattr(_rclpy, "Subscription", None), "take_message")),
        ("Node._parameter_overrides", "_parameter_overrides" in Node.__init__.__code__.co_names),
        ("LifecycleNodeMixin._service_change_state", _lifecycle_service_named()),
        *((f"WaitSet.{m}", hasattr(getattr(_rclpy, "WaitSet", None), m)) for m in (
            "clear_entities", "add_guard_condition", "wait", "destroy_when_not_in_use")),
        ("Subscription handle .pointer", _has_data_descriptor(getattr(_rclpy, "Subscription", None), "pointer")),
        ("Subscription.event_handlers", _subscription_has_event_handlers()),
        *((f"EventHandler.{m}", _event_handler_has(m)) for m in ("add_to_wait_set", "is_ready", "take_data")),
    ) if not ok]
    if missing:
        raise RuntimeError(f"rclpy changed its private API that fracdamp_ros.ros.rclpy_private uses: {missing}")


def _lifecycle_service_named() -> bool:
    from rclpy.lifecycle.node import LifecycleNodeMixin
    return "_service_change_state" in LifecycleNodeMixin.__init__.__code__.co_names


def _has_data_descriptor(cls, name: str) -> bool:
    return cls is not None and hasattr(cls, name)


def _subscription_has_event_handlers() -> bool:
    from rclpy.subscription import Subscription
    return "event_handlers" in Subscription.__init__.__code__.co_names


def _event_handler_has(name: str) -> bool:
    from rclpy.event_handler import EventHandler
    return callable(getattr(EventHandler, name, None))
