import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from navscope.trajectory import (
    Trajectory,
    TrajectoryFormatError,
    compose,
    inverse,
    read_kitti,
    read_tum,
    relative,
    write_kitti,
    write_tum,
)

poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi - 1e-9))


@given(poses, poses)
def test_relative_inverts_compose(a, b):
    c = compose(a, b)
    np.testing.assert_allclose(relative(a, c), b, atol=1e-9)
    np.testing.assert_allclose(compose(a, inverse(a)), [0, 0, 0], atol=1e-9)


def test_compose_known_case():
    np.testing.assert_allclose(compose([1, 2, np.pi / 2], [1, 0, 0]), [1, 3, -np.pi + np.pi / 2 + np.pi], atol=1e-12)


def test_tum_and_kitti_round_trip(tmp_path):
    t = np.linspace(0, 10, 11)
    p = np.column_stack([np.sin(t), np.cos(t), np.linspace(-3, 3, 11)])
    tr = Trajectory(t, p)
    write_tum(tr, tmp_path / "a.tum")
    back = read_tum(tmp_path / "a.tum")
    np.testing.assert_allclose(back.poses, tr.poses, atol=1e-8)
    np.testing.assert_allclose(back.t, t, atol=1e-9)
    write_kitti(tr, tmp_path / "a.txt", tmp_path / "times.txt")
    back = read_kitti(tmp_path / "a.txt", tmp_path / "times.txt")
    np.testing.assert_allclose(back.poses, tr.poses, atol=1e-8)


def test_tum_bad_line_names_file_and_line(tmp_path):
    f = tmp_path / "bad.tum"
    f.write_text("# header\n0 0 0 0 0 0 0 1\n1 0 x 0 0 0 0 1\n")
    with pytest.raises(TrajectoryFormatError, match=r"bad.tum:3: non-numeric"):
        read_tum(f)


def test_increments_chain_back():
    t = np.arange(5.0)
    p = np.array([[0, 0, 0], [1, 0, 0.1], [2, 0.5, 0.3], [2.5, 1, 1.0], [2, 2, 2.0]])
    tr = Trajectory(t, p)
    back = Trajectory.from_increments(t, tr.increments(), start=p[0])
    np.testing.assert_allclose(back.poses, p, atol=1e-12)
