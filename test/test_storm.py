"""A parameter storm: 200 bearing sets from one client in quick succession
(every tenth with an invalid α) — every request answered with ROS's
semantics (set_parameters: a verdict per parameter; set_parameters_atomically:
all or nothing), the plant ending on the last valid values, and the latched
eigenmodes those of the final bearings (the builds coalesced)."""
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import call, running_node, spin_until  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from fracdamp_ros.core.eigen import complex_modes  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("storm")]
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _double(name, v):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v)))


def _set(i):
    """Request i: k, c, α of both bearings; every tenth with the left α out of range."""
    left_alpha = 1.5 if i % 10 == 9 else 0.5 + 0.002 * i
    return [_double("bearing_left.k", 1e4 + 10 * i), _double("bearing_left.c", 50.0 + i),
            _double("bearing_left.alpha", left_alpha), _double("bearing_right.k", 2e4 - 10 * i),
            _double("bearing_right.c", 80.0 + i), _double("bearing_right.alpha", 0.9 - 0.002 * i)]


def test_a_storm_is_answered_with_ros_semantics_and_ends_on_the_last_valid_values(install, tmp_path, ros):
    ns, n = "/storm", 200
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns=ns):
        cli = ros.create_client(SetParameters, f"{ns}/shaft/set_parameters", qos_profile=DEEP)
        assert cli.wait_for_service(timeout_sec=30)
        futures = []
        for i in range(n):
            futures.append(cli.call_async(SetParameters.Request(parameters=_set(i))))
            rclpy.spin_once(ros, timeout_sec=0.0)
        assert spin_until(ros, lambda: all(f.done() for f in futures), 300), (
            f"{sum(f.done() for f in futures)} of {n} answered (hang?)")
        for i, f in enumerate(futures):       # a verdict per parameter: only the bad α refused
            ok = [r.successful for r in f.result().results]
            assert ok == [True, True, i % 10 != 9, True, True, True], (i, ok)
            if i % 10 == 9:
                assert "alpha" in f.result().results[2].reason
        names = ["bearing_left.k", "bearing_left.c", "bearing_left.alpha", "bearing_right.k", "bearing_right.c",
                 "bearing_right.alpha"]
        got = [v.double_value for v in call(ros, GetParameters, f"{ns}/shaft/get_parameters",
                                            GetParameters.Request(names=names)).values]
        last = n - 1
        want = [1e4 + 10 * last, 50.0 + last, 0.5 + 0.002 * (last - 1), 2e4 - 10 * last, 80.0 + last,
                0.9 - 0.002 * last]               # request 199 had the bad α: the left one of 198 stays
        np.testing.assert_allclose(got, want, rtol=1e-12)
        # all or nothing: one bad value refuses the whole atomic set, and nothing changes
        req = SetParametersAtomically.Request(parameters=[_double("bearing_left.k", 3e4),
                                                          _double("bearing_right.alpha", -0.1)])
        res = call(ros, SetParametersAtomically, f"{ns}/shaft/set_parameters_atomically", req).result
        assert not res.successful and res.reason
        again = [v.double_value for v in call(ros, GetParameters, f"{ns}/shaft/get_parameters",
                                              GetParameters.Request(names=names)).values]
        assert again == got
        # the latched eigenmodes end as those of the final bearings
        ref = complex_modes(Shaft(ShaftGeometry(), Bearing(*want[:3]), Bearing(*want[3:])), 10).omega
        modes = []
        ros.create_subscription(Float64MultiArray, f"{ns}/eigenmodes", lambda m: modes.append(m),
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                           durability=DurabilityPolicy.TRANSIENT_LOCAL))

        def final():
            if not modes:
                return False
            rows = np.asarray(modes[-1].data).reshape(modes[-1].layout.dim[0].size, -1)
            return np.allclose(rows[:, 0], ref, rtol=1e-9)
        assert spin_until(ros, final, 60), "the eigenmodes never reached the final bearings' (hang?)"
