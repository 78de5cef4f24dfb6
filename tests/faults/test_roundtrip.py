"""Round trips (issue 15): the ROS 2 bag written from any dataset navscope reads is read back into the same
dataset, metadata, world and events included (MCAP -> ROS 2 bag -> MCAP), and a CARMEN log read and written
as each format reads back the same (properties over generated datasets)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from navscope.dataset import Event
from navscope.io import load, save
from navscope.io.synthetic import synthetic_dataset
from navscope.trajectory import read_tum

# text that JSON and YAML writers must escape: backslashes, quotes, line breaks, tabs, non-ASCII
TRICKY = st.text(alphabet=st.sampled_from(list("ab \\\"'\n\t:#{}[]-é€\u2028")), max_size=40)
# few examples (each writes and reads four files); no shrinking, which would take minutes on these inputs
SETTINGS = settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
)


@st.composite
def datasets(draw):
    ds = synthetic_dataset(
        n_scans=draw(st.integers(2, 12)),
        n_beams=draw(st.integers(3, 40)),
        seed=draw(st.integers(0, 10_000)),
        imu_per_scan=draw(st.integers(1, 3)),
        t0=draw(st.sampled_from([0.0, 1.5, 976052857.337530])),
    )
    ds.meta["world"] = "name: w\n# " + draw(TRICKY) + "\nwalls: []\n"
    ds.meta["world_name"] = "w" + draw(TRICKY)
    ds.meta["provenance"] = {"note": draw(TRICKY), "list": [draw(TRICKY), 1, 2.5, None, True]}
    ds.events.append(
        Event("contact", float(ds.scans.t[0]), float(ds.scans.t[-1]), (1.0, -2.0, 0.25), 1.5, {"body": draw(TRICKY)})
    )
    return ds


def _same_streams(a, b, ranges_atol: float = 0.0, t_atol: float = 0.0, pose_atol: float = 1e-12, names=None) -> None:
    for name in names or a.streams():
        sa, sb = getattr(a, name), getattr(b, name)
        assert sb is not None, name
        np.testing.assert_allclose(sb.t, sa.t, rtol=0, atol=t_atol, err_msg=name)
        if name == "scans":
            va, vb = sa.valid_mask(), sb.valid_mask()
            np.testing.assert_array_equal(vb, va)
            np.testing.assert_allclose(sb.ranges[vb], sa.ranges[va], rtol=0, atol=ranges_atol)
            for k in ("angle_min", "angle_increment"):
                assert abs(getattr(sb, k) - getattr(sa, k)) < 1e-9, k
        elif hasattr(sa, "poses"):
            np.testing.assert_allclose(sb.poses, sa.poses, rtol=0, atol=pose_atol, err_msg=name)


def _same_description(a, b) -> None:
    assert b.meta.get("world") == a.meta.get("world")
    for k in ("world_name", "seed", "models", "provenance"):
        assert b.meta.get(k) == a.meta.get(k), k
    assert [e.to_dict() for e in b.events] == [e.to_dict() for e in a.events]


@SETTINGS
@given(datasets())
def test_mcap_to_ros2_bag_to_mcap(ds):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        a = load(save(ds, d / "a.mcap"))
        b = load(save(a, d / "bag"))
        c = load(save(b, d / "c.mcap"))
        for x in (b, c):
            _same_streams(a, x)
            _same_description(a, x)
            assert x.meta["warnings"] == []


@SETTINGS
@given(datasets())
def test_carmen_to_each_format(ds):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        a = load(save(ds, d / "a.clf"))
        _same_description(ds, a)
        assert a.meta["warnings"] == []
        for name in ("b.mcap", "bag", "b.clf", "b.clf.gz"):
            b = load(save(a, d / name))
            _same_description(a, b)
            assert b.meta["warnings"] == [], name
            carmen = name.startswith("b.clf")
            _same_streams(
                a,
                b,
                ranges_atol=5e-4 if carmen else 4e-6,
                t_atol=1e-6 if carmen else 1e-9,
                pose_atol=1e-6 if carmen else 1e-12,
                names=("scans", "odom", "ground_truth"),
            )
        tum = read_tum(save(a, d / "b.tum"))
        np.testing.assert_allclose(tum.t, a.ground_truth.t, rtol=0, atol=1e-9)
        np.testing.assert_allclose(tum.poses, a.ground_truth.poses, rtol=0, atol=1e-9)
