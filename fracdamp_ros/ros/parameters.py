"""The node's ROS parameters, declared from the one table of them
(``fracdamp_ros.params.PARAMS``: default, description, range, read-only):
the descriptors ``ros2 param describe`` shows, an integer accepted wherever
a double is meant, and a refusal to start on an unknown or empty override.
What a value may be, and what a change does, is decided in ``params``
(pure Python); this module is only the rclpy side of it.
"""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ..params import PARAMS, layout, table
from . import rclpy_private

# set by rclpy itself, not in the table
ROS_OWN = ("use_sim_time", "start_type_description_service")


class StartupError(RuntimeError):
    """The node cannot start as configured; the message says why."""


def as_double(prm: Parameter, params=PARAMS) -> Parameter:
    """An integer given for a double parameter (YAML ``k: 20000``,
    ``-p k:=5000``, ``ros2 param set ... k 5000``) becomes that double."""
    spec = params.get(prm.name)
    if spec is not None and isinstance(spec.default, float) and prm.type_ == Parameter.Type.INTEGER:
        return Parameter(prm.name, Parameter.Type.DOUBLE, float(prm.value))
    return prm


def descriptor(default, desc: str, rng, read_only: bool) -> ParameterDescriptor:
    if isinstance(default, float):
        desc += " [double; an integer value is accepted]"
    d = ParameterDescriptor(description=desc, read_only=read_only)
    if rng is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]), to_value=float(rng[1]),
                                                         step=0.0)]
    return d


def declare(node) -> dict:
    """Declare every parameter of the table on ``node`` (its overrides, from
    the command line and parameter files, coerced first; integers for
    doubles accepted from then on too) and return their values.  Raises
    StartupError for an override that is unknown, empty or invalid."""
    overrides = rclpy_private.parameter_overrides(node)     # rclpy's, before declaration
    try:          # the model and the names listed decide which bearing_<name>.*, disk_<name>.*, ... exist
        params = table(**layout({k: v.value for k, v in overrides.items()}))
    except ValueError as e:
        raise StartupError(str(e)) from None
    for name, value in list(overrides.items()):
        overrides[name] = as_double(value, params)
        if value.type_ == Parameter.Type.NOT_SET:
            raise StartupError(f"parameter {name} has no value in the parameter file")
    for name, (default, desc, rng, ro) in params.items():
        if default == [] and name in overrides:   # a list given: declared with its value's type
            default = overrides[name].get_parameter_value()   # ([] alone would be taken for a byte array)
        try:
            node.declare_parameter(name, default, descriptor(default, desc, rng, ro))
        except Exception as e:  # InvalidParameterValue/Type from an override
            raise StartupError(f"parameter {name}: {e}") from None
    unknown = sorted(k for k in overrides if k not in params and k not in ROS_OWN)
    if unknown:
        hint = " (a bearing's parameters need its name in `bearings`)" if any(
            k.startswith("bearing_") for k in unknown) else ""
        raise StartupError(f"unknown parameter(s) {unknown}: refusing to start{hint} "
                           f"(known: see `ros2 param describe` or the README)")
    node.add_pre_set_parameters_callback(lambda changed: [as_double(p, params) for p in changed])
    return {name: node.get_parameter(name).value for name in params}
