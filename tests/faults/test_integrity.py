"""Catalogue, "hangs" and "integrity" (issue 26, item 4): YAML with duplicate keys, alias bombs or deep
nesting is refused before any walk (H1, S9, U4), a named pipe is read once or refused (H2, S2), and MCAP
chunk, attachment and data-section CRCs are verified, ``--lenient`` skipping a damaged chunk with a word (S1)."""

from __future__ import annotations

import json
import os
import struct
import tempfile
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navscope.errors import ConfigError, InputError
from navscope.io import load, save
from navscope.io.synthetic import synthetic_dataset
from navscope.sim import world_text

# ------------------------------------------------------------------ H1, S9, U4: YAML
LEVELS = "abcdefghi"


def _bomb(key: str = "junk") -> str:
    """Nine levels of ten aliases each: 10^9 leaves in under 600 bytes."""
    out = [f"{key}:", "  a: &a [x, x, x, x, x, x, x, x, x, x]"]
    for prev, cur in zip(LEVELS, LEVELS[1:]):
        out.append(f"  {cur}: &{cur} [" + ", ".join([f"*{prev}"] * 10) + "]")
    return "\n".join(out) + "\n"


def _deep(key: str = "junk", n: int = 3000) -> str:
    return f"{key}: " + "[" * n + "]" * n + "\n"


def _world_with(extra: str) -> str:
    return world_text("box-room") + extra


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "bad,what", [(_bomb(), "aliases"), (_deep(), "nested deeper"), ("name: again\n", "duplicate key 'name'")]
)
def test_world_yaml_bombs_duplicates_and_nesting_are_refused(tmp_path, cli, bad, what):
    text = world_text("box-room")
    assert "\nname:" in text  # the built-in world gives its name: an appended name repeats the key
    w = tmp_path / "w.yaml"
    w.write_text(text + bad)
    msg = cli.fails("simulate", "--world", w, "--duration", "1", "--out", tmp_path / "x.mcap")
    assert str(w) in msg and what in msg and "line" in msg, msg
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "bad,what",
    [
        (_bomb("vo-nn-at"), "aliases"),
        ("vo-nn-at: {max_iterations: 5, max_iterations: 9}\n", "duplicate key 'max_iterations'"),
        (_deep("vo-nn-at"), "nested deeper"),
    ],
)
def test_config_yaml_is_read_safely(small_clf, tmp_path, cli, bad, what):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(bad)
    msg = cli.fails("run", small_clf, "--out", tmp_path / "R", "--config", cfg, "--solutions", "encoder")
    assert str(cfg) in msg and what in msg, msg


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "bad,what", [(_bomb(), "aliases"), ("seeds: [2]\n", "duplicate key 'seeds'"), (_deep(), "nested deeper")]
)
def test_campaign_yaml_is_read_safely(tmp_path, bad, what):
    from navscope.campaign import load_spec

    c = tmp_path / "c.yaml"
    c.write_text("worlds: [box-room]\nseeds: [1]\nduration: 1\nsolutions: [encoder]\n" + bad)
    with pytest.raises(ConfigError, match=what):
        load_spec(c)


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "bad,what", [(_bomb(), "aliases"), ("seed: 2\n", "duplicate key 'seed'"), (_deep(), "nested deeper")]
)
def test_spec_yaml_is_read_safely(tmp_path, bad, what):
    from navscope.run.spec import load_spec

    s = tmp_path / "s.yaml"
    s.write_text("world: box-room\nseed: 1\nexpect: [{kind: none}]\n" + bad)
    with pytest.raises(ConfigError, match=what):
        load_spec(s)


def test_safe_load_keeps_what_yaml_allows():
    from navscope.base.yamlsafe import safe_load

    assert safe_load("a: &x [1, 2]\nb: *x\nc: {<<: {d: 1}, e: 2}\n") == {
        "a": [1, 2],
        "b": [1, 2],
        "c": {"d": 1, "e": 2},
    }
    assert safe_load("") is None
    with pytest.raises(yaml.YAMLError, match="recursive alias"):
        safe_load("&a [*a]")


@settings(max_examples=40, deadline=None)
@given(
    st.recursive(
        st.one_of(st.integers(), st.text(max_size=3), st.none()),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=3), c, max_size=4),
        max_leaves=30,
    )
)
def test_safe_load_reads_what_safe_dump_writes(doc):
    from navscope.base.yamlsafe import safe_load

    assert safe_load(yaml.safe_dump(doc)) == doc


# ------------------------------------------------------------------ H2, S2: pipes
@pytest.mark.timeout(30)
def test_a_named_pipe_without_writer_is_refused_not_waited_for(tmp_path, cli):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    msg = cli.fails("info", fifo)
    assert f"{fifo}: a pipe or device that gave no data" in msg


def _feed(fifo: Path, data: bytes) -> threading.Thread:
    def write() -> None:
        with open(fifo, "wb") as fh:
            for i in range(0, len(data), 1000):  # in small pieces, as a slow producer would
                fh.write(data[i : i + 1000])

    th = threading.Thread(target=write, daemon=True)
    th.start()
    return th


@pytest.mark.timeout(60)
@pytest.mark.parametrize("suffix", [".clf", ".mcap", ".clf.gz"])
def test_a_log_through_a_pipe_is_read_whole(small, tmp_path, suffix):
    """S2: sniffing the format consumed the first 4 KB of a pipe; the copy read once keeps every scan."""
    f = save(small, tmp_path / f"log{suffix}")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    th = _feed(fifo, f.read_bytes())
    ds = load(fifo)
    th.join(10)
    ref = load(f)
    assert len(ds.scans.t) == len(ref.scans.t) == len(small.scans.t)
    assert np.array_equal(ds.scans.ranges, ref.scans.ranges, equal_nan=True)
    assert ds.meta.get("path", str(fifo)) == str(fifo)


@pytest.mark.timeout(60)
def test_a_bad_log_through_a_pipe_names_the_pipe(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    th = _feed(fifo, b"FLASER 3 1 2 x 0 0 0 0 0 0 0 0 h 0\n" * 3)
    with pytest.raises(InputError) as exc:
        load(fifo)
    th.join(10)
    assert str(fifo) in str(exc.value) and "navscope-stream" not in str(exc.value)


# ------------------------------------------------------------------ S1: MCAP CRCs
def _mcap(tmp: Path, compression: str = "none") -> Path:
    from navscope.io.mcap_io import write_mcap

    return write_mcap(
        synthetic_dataset(n_scans=40, n_beams=31, seed=3), tmp / "m.mcap", compression=compression, chunk_size=4096
    )


def _records(data: bytes):
    """(opcode, offset of the record, offset of its body, length) of the top-level records."""
    pos = 8
    while pos + 9 <= len(data):
        op, n = struct.unpack_from("<BQ", data, pos)
        yield op, pos, pos + 9, n
        pos += 9 + n
        if op == 0x02:
            return


def _chunk_records_offset(data: bytes, body: int) -> int:
    (clen,) = struct.unpack_from("<I", data, body + 28)
    return body + 28 + 4 + clen + 8


def _equal(a, b) -> bool:
    for name in ("scans", "odom", "ground_truth", "imu"):
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None):
            return False
        if x is None:
            continue
        if not np.array_equal(x.t, y.t):
            return False
        for f in ("ranges", "poses", "gyro"):
            if hasattr(x, f) and not np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True):
                return False
    return True


def test_a_damaged_chunk_is_refused_and_lenient_skips_it(tmp_path, cli):
    f = _mcap(tmp_path)
    data = bytearray(f.read_bytes())
    chunks = [(pos, body) for op, pos, body, _ in _records(bytes(data)) if op == 0x06]
    assert len(chunks) >= 3
    pos, body = chunks[1]
    data[_chunk_records_offset(bytes(data), body) + 40] ^= 0x10
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    msg = cli.fails("info", bad)
    assert f"{bad}: chunk at byte {pos} is damaged" in msg and "--lenient skips" in msg
    ds = load(bad, lenient=True)
    assert any(f"chunk at byte {pos} is damaged" in w and "skipped" in w for w in ds.meta["warnings"])
    assert 0 < len(ds.scans.t) < 40


def test_a_damaged_record_outside_the_chunks_is_refused(tmp_path):
    f = _mcap(tmp_path)
    data = bytearray(f.read_bytes())
    chunk_pos, chunk_body = next((p, b) for op, p, b, _ in _records(bytes(data)) if op == 0x06)
    data[chunk_body + 2] ^= 0x01  # the chunk's message_start_time: not under the chunk's own CRC
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError, match="the data section is damaged"):
        load(bad)
    assert any("data section is damaged" in w for w in load(bad, lenient=True).meta["warnings"])


def test_a_damaged_attachment_is_refused(tmp_path):
    f = _mcap(tmp_path)
    data = f.read_bytes()
    att = [(p, b, n) for op, p, b, n in _records(data) if op == 0x09]
    if not att:  # our writer keeps the world as metadata; add an attachment as another tool would
        from mcap.writer import Writer

        g = tmp_path / "a.mcap"
        with open(g, "wb") as fh:
            w = Writer(fh)
            w.start()
            w.add_attachment(1, 1, "world.yaml", "text/yaml", b"name: x\n" * 20)
            w.finish()
        data = g.read_bytes()
        att = [(p, b, n) for op, p, b, n in _records(data) if op == 0x09]
    p, b, n = att[0]
    bad_bytes = bytearray(data)
    bad_bytes[b + n - 10] ^= 0x04  # inside the attachment's data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(bad_bytes))
    with pytest.raises(
        InputError, match="attachment 'world.yaml' at byte .* is damaged|data section is damaged|damaged"
    ):
        load(bad)


_REF: dict[str, bytes] = {}


def _ref(compression: str) -> bytes:
    if compression not in _REF:
        with tempfile.TemporaryDirectory() as d:
            _REF[compression] = _mcap(Path(d), compression).read_bytes()
    return _REF[compression]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.sampled_from(["none", "zstd"]), st.data())
def test_a_single_bit_flip_never_loads_different_data(tmp_path_factory, compression, data):
    """S1 as a law: a file with one bit flipped anywhere before its summary loads the same dataset or is
    refused with the file named (126 of 400 flips loaded different data before CRCs were checked)."""
    raw = bytearray(_ref(compression))
    end = next(p for op, p, _, _ in _records(bytes(raw)) if op == 0x0F)  # the data section
    i = data.draw(st.integers(8, end - 1))
    raw[i] ^= 1 << data.draw(st.integers(0, 7))
    f = tmp_path_factory.mktemp("flip") / "f.mcap"
    f.write_bytes(bytes(raw))
    try:
        ds = load(f)
    except InputError as exc:
        assert str(f) in str(exc)
        return
    g = tmp_path_factory.mktemp("ref") / "r.mcap"
    g.write_bytes(_ref(compression))
    ref = load(g)
    assert _equal(ds, ref), f"byte {i} flipped: loaded different data"
    assert json.dumps(ds.meta.get("world", ""), default=str) == json.dumps(ref.meta.get("world", ""), default=str)
