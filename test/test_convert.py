"""JointStateWriter: a refilled message is the message built fresh, byte for byte."""
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from jethr2_msgs_py import contract
from jethr2_msgs_py.convert import JointStateWriter, joint_state_msg, ns_from_time

NAMES = contract.JOINT_NAMES
floats = st.floats(allow_nan=True, allow_infinity=True)
values = st.lists(floats, min_size=len(NAMES), max_size=len(NAMES))


@given(st.integers(0, 2**63 - 1), values, values, st.booleans())
def test_a_refilled_message_serialises_as_a_fresh_one(stamp_ns, position, effort, with_effort):
    writer = JointStateWriter(NAMES)
    writer.msg(12345, velocity=[1.0] * len(NAMES))  # what the last publication carried
    effort = effort if with_effort else ()
    refilled = writer.msg(stamp_ns, position=position, effort=effort)
    fresh = joint_state_msg(stamp_ns, NAMES, position=position, effort=effort)
    assert serialize_message(refilled) == serialize_message(fresh)
    assert ns_from_time(refilled.header.stamp) == stamp_ns


def test_named_takes_every_name_in_the_writers_order_and_refuses_a_wrong_length():
    writer = JointStateWriter(contract.FAN_NAMES)
    thrusts = {name: float(i) for i, name in enumerate(reversed(contract.FAN_NAMES))}
    msg = writer.named(7, 'effort', thrusts)
    assert dict(zip(msg.name, msg.effort)) == thrusts and list(msg.position) == []
    with pytest.raises(KeyError):
        writer.named(7, 'effort', {contract.LEFT_FOOT_FAN: 1.0})
    with pytest.raises(ValueError, match='3 values for 4 names'):
        writer.msg(7, effort=[1.0, 2.0, math.nan])
