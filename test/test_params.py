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
