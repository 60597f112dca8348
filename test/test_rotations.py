"""rotate() and rotate_back() stand for rotation_matrix(q) @ v and its transpose's, which the
plant's fan forces and IMU used to compute."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from jethr2_msgs_py.rotations import quaternion_from_euler, rotate, rotate_back, rotation_matrix

angles = st.floats(-math.pi, math.pi)
components = st.floats(-100.0, 100.0)


@given(angles, angles, angles, st.tuples(components, components, components))
def test_rotate_is_the_rotation_matrix_applied(roll, pitch, yaw, vector):
    q = quaternion_from_euler(roll, pitch, yaw)
    assert rotate(q, vector) == pytest.approx(rotation_matrix(q) @ np.array(vector), abs=1e-9)


@given(angles, angles, angles, st.tuples(components, components, components))
def test_rotate_back_is_the_transpose_applied(roll, pitch, yaw, vector):
    q = quaternion_from_euler(roll, pitch, yaw)
    assert rotate_back(q, vector) == pytest.approx(rotation_matrix(q).T @ np.array(vector),
                                                   abs=1e-9)
    assert rotate_back(q, rotate(q, vector)) == pytest.approx(vector, abs=1e-9)


def test_a_quarter_turn_about_z_takes_x_to_y():
    assert rotate(quaternion_from_euler(0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)) == \
        pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
