"""`ros2 run fracdamp_ros shaft_lifecycle_node`: the plant as a managed
(lifecycle) node, named ``shaft`` like the plain one.

* unconfigured at start, and silent: only its parameters and the lifecycle
  services exist; a transition that is not valid from the present state
  (activate while unconfigured, configure twice) is answered
  ``success: false`` and changes nothing;
* ``configure`` builds the model and its topics, services and threads from
  the parameters (as ``shaft_node`` does at start); a configuration that
  cannot be built fails the transition, with the reason in the log; until
  the first ``activate`` inputs are refused and counted, and /diagnostics
  says "inactive";
* ``activate`` starts the clock, the stepping, the publishing and the
  recording; ``deactivate`` holds the clock (no steps; inputs refused and
  counted on /diagnostics, which then says so); ``activate`` again resumes,
  its clock counting from then;
* ``cleanup`` finishes the MCAP and takes the plant off the node (back to
  unconfigured); ``shutdown`` finishes the MCAP, from any state.
"""
from __future__ import annotations

import sys
import threading

from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from .rclpy_private import guard_change_state
from .shaft_node import Plant, declare, serve, validate_result


class ShaftLifecycleNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__("shaft", automatically_declare_parameters_from_overrides=False, **kwargs)
        guard_change_state(self)                 # a wrong transition is refused, never fatal
        self.params = declare(self)              # raises StartupError, as shaft_node does
        self.plant = None
        self.finished = threading.Event()
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

    def _validate(self, params):
        return self.plant.validate(params) if self.plant else validate_result(self.params, params)

    def _apply(self, params):
        if self.plant:
            self.plant.apply(params)
        else:
            self.params.update({p.name: p.value for p in params if p.name in self.params})

    # ----------------------------------------------------------- transitions
    def on_configure(self, state):
        try:
            self.plant = Plant(self, self.params)       # one dict: changes while configured outlive cleanup
        except (ValueError, ArithmeticError, OSError) as e:
            self.get_logger().error(f"configure failed: {e}")
            return TransitionCallbackReturn.FAILURE
        self.finished = self.plant.finished
        self.plant.hold()                               # inputs refused and counted until activate
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        self.plant.activate()
        return super().on_activate(state)

    def on_deactivate(self, state):
        self.plant.deactivate()
        return super().on_deactivate(state)

    def on_cleanup(self, state):
        self._finish()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        self._finish()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        self._finish()
        return TransitionCallbackReturn.SUCCESS

    def _finish(self):
        """Finish the MCAP and take the plant off the node."""
        if self.plant is not None:
            self.plant.close()
            self.plant.destroy()
            self.plant = None


def main(args=None):
    # a signal in any state: the MCAP is finished
    return serve("shaft_lifecycle_node", ShaftLifecycleNode, lambda node: None, lambda node: node._finish(), args)


if __name__ == "__main__":
    sys.exit(main())
