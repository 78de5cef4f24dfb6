"""Issue 26, hour-long logs: the Foxglove export grows linearly with the log. Each path message holds at most
PATH_MAX_POSES poses (the recent ones as they are, older ones thinned by a power-of-two stride), so twice the
log is twice the path poses, not four times."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from navscope.foxglove.export import PATH_MAX_POSES, PATH_RECENT, export_foxglove, thinned_path


@given(st.integers(0, 200_000))
def test_a_thinned_path_is_bounded_and_keeps_its_start_and_recent_poses(m):
    idx = thinned_path(m)
    assert len(idx) <= PATH_MAX_POSES
    assert idx == sorted(set(idx)) and all(0 <= i < m for i in idx)
    if m:
        assert idx[0] == 0 and idx[-min(m, PATH_RECENT) :] == list(range(m - min(m, PATH_RECENT), m))
    if m <= PATH_MAX_POSES:
        assert idx == list(range(m))


@given(st.integers(PATH_MAX_POSES + 1, 100_000))
def test_the_thinned_vertices_change_only_when_the_stride_doubles(m):
    """One more pose keeps every older vertex shown unless the stride doubles (no flicker each second)."""
    a, b = thinned_path(m), thinned_path(m + 1)
    head_a = [i for i in a if i < m - PATH_RECENT]
    head_b = [i for i in b if i < m - PATH_RECENT]
    stride_a = head_a[1] - head_a[0] if len(head_a) > 1 else 1
    stride_b = head_b[1] - head_b[0] if len(head_b) > 1 else 1
    if stride_a == stride_b:
        assert set(head_a) <= set(b)


def _path_poses(tmp_path, n: int) -> int:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from navscope.io.synthetic import synthetic_dataset
    from navscope.nav import run_solutions

    run = run_solutions(synthetic_dataset(n_scans=n, n_beams=11, seed=1), tmp_path / f"r{n}", solutions="encoder")
    out = tmp_path / f"e{n}.mcap"
    export_foxglove(run, out)
    total = 0
    with open(out, "rb") as fh:
        for _, ch, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if ch.topic == "/encoder/path":
                total += len(msg.poses)
    return total


def test_twice_the_log_is_twice_the_path(tmp_path):
    small, large = _path_poses(tmp_path, 3000), _path_poses(tmp_path, 6000)
    assert large <= 2.2 * small, (small, large)
