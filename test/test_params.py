"""The parameter table and the validation of a change: pure Python, fuzzed,
no ROS needed."""
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from fracdamp_ros.params import PARAMS, defaults, validate_changes


@settings(max_examples=500, deadline=None)
@given(name=st.sampled_from(sorted(PARAMS) + ["bogus", "bearing_left.stiffnes"]),
       value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                       st.booleans(), st.text(max_size=8)))
def test_fuzz_parameter_validation(name, value):
    cur = defaults()
    try:
        validate_changes(cur, {name: value})
    except ValueError as e:
        assert str(e)       # a reason, never another exception type
        return
    # accepted: changeable, right type, in range, and the plant can be built
    default, _, rng, ro = PARAMS[name]
    assert not ro
    assert type(value) is type(default) or (isinstance(default, float) and type(value) is int)
    if rng is not None:
        assert rng[0] <= value <= rng[1]


def test_parameter_reasons_name_the_parameter():
    cur = defaults()
    for change, word in (({"bearing_left.alpha": 1.5}, "bearing_left.alpha"),
                         ({"bearing_left.k": "stiff"}, "type"),
                         ({"shaft.elements": 10}, "read-only"),
                         ({"bearing_right.c": float("nan")}, "finite"),
                         ({"force.node": 61}, "force.node"),
                         ({"nope": 1.0}, "unknown")):
        with pytest.raises(ValueError, match=word):
            validate_changes(cur, change)


def _rotor(**changes):
    from fracdamp_ros.params import layout
    v = {"model": "rotor", "disks": ["d"], "unbalances": ["u"], "probes": ["px", "py"]}
    v = {**defaults(**layout(v)), **v, "disk_d.position": 0.5, "unbalance_u.position": 0.5}
    v.update(changes)
    return v


def test_rotor_parameters_by_name_and_per_direction():
    """model rotor: its own defaults (128 substeps, 12 elements), a disk,
    an unbalance and probes by name with their parameters, bearings whose
    per-direction values default to k, c, alpha; each bad value refused
    with its parameter named."""
    from fracdamp_ros.params import plant_config, table
    t = table("rotor", bearings=["left", "right"], disks=["d"], unbalances=["u"], probes=["px"])
    assert t["substeps"].default == 128 and t["shaft.elements"].default == 12
    assert {"disk_d.m", "unbalance_u.magnitude", "probe_px.angle", "bearing_left.kyy", "rotor.speed"} <= set(t)
    assert t["bearing_left.k"].read_only and not t["rotor.speed"].read_only
    assert "rotor.speed" not in table()                       # the shaft has none of them
    cfg = plant_config(_rotor(**{"bearing_left.kyy": 3e6, "probe_py.angle": 1.5}))
    (n0, b0), (n1, b1) = cfg.rotor.bearings
    assert (n0, n1) == (0, 12) and b0.kxx == 1e4 and b0.kyy == 3e6 and b1.kyy == b1.kxx
    assert [p.node for p in cfg.rotor.probes] == [6, 6] and cfg.rotor.probes[1].angle == 1.5
    assert cfg.rotor.disks[0][0] == 6 and cfg.rotor.unbalances == ((6, 1e-4, 0.0),)
    cur = _rotor()
    for change, word in (({"bearing_left.kxx": -0.5}, "bearing_left.kxx"), ({"disk_d.position": 2.0}, "disk d"),
                         ({"rotor.speed": 2000.0}, "rotor.max_speed"),
                         ({"sync.mode": "follow", "sync.inputs": ["force"]}, "joint_commands"),
                         ({"probes": ["Bad"]}, "probes")):
        with pytest.raises(ValueError, match=word):
            validate_changes(cur, change, running=False)
    validate_changes(cur, {"rotor.speed": 300, "rotor.max_acceleration": 50.0})      # live; an int for a double
    with pytest.raises(ValueError, match="read-only"):
        validate_changes(cur, {"bearing_left.k": 2e6})
