"""A pose stream sampled at other stamps: :func:`poses_at`, shared by the solutions, the interlace estimate
and the later stages (figures, the Foxglove export). It sits below :mod:`navscope.nav.solutions` and
:mod:`navscope.nav.interlace` so that neither imports the other for it.
"""

from __future__ import annotations

import numpy as np

from navscope.trajectory import Trajectory

__all__ = ["poses_at"]


def poses_at(t_stream: np.ndarray, poses: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Poses of a stream at times ``t_query``.

    When the stream has one sample per query at the same stamps (a CARMEN log's odometry, which comes with
    each scan), its poses are used as they are, in file order; this keeps logs whose clock steps backwards
    usable. Otherwise by linear interpolation of position and unwrapped heading over the stream sorted by time
    (clamped at the ends).
    """
    t_stream = np.asarray(t_stream, dtype=float)
    t_query = np.asarray(t_query, dtype=float)
    if t_stream.shape == t_query.shape and np.allclose(t_stream, t_query, rtol=0.0, atol=1e-6):
        return np.asarray(poses, dtype=float).copy()
    order = np.argsort(t_stream, kind="stable")
    ts = t_stream[order]
    ps = np.asarray(poses, dtype=float)[order]
    keep = np.concatenate([[True], np.diff(ts) > 0])
    ts, ps = ts[keep], ps[keep]
    if ts.shape[0] == 1:
        return np.repeat(ps, t_query.shape[0], axis=0)
    return Trajectory(ts, ps).interpolate(t_query)
