"""Fuzzing every capture parser (hypothesis): only InputError, never another exception.

Inputs are valid recordings with random insertions, deletions and overwrites, plus arbitrary bytes. The test
suite runs ``HP6GLUE_FUZZ_EACH`` inputs per parser (300 by default, to keep CI short); the campaign of
10,000+ per parser in child processes is ``benchmarks/fuzz_campaign.py`` (docs/robustness.md), and
``HP6GLUE_FUZZ_EACH=2000 pytest tests/python/test_capture_fuzz.py`` runs this file at depth.
"""

from __future__ import annotations

import io
import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hp6glue import frames
from hp6glue.capture import read_bytes
from hp6glue.capture.writers import (
    TrackerFrames,
    binary_bytes,
    write_ascii,
    write_corpus_csv,
    write_fieldtrip_csv,
)
from hp6glue.errors import InputError

N_EACH = int(os.environ.get("HP6GLUE_FUZZ_EACH", "300"))  # per parser/layout (5 of them)


def _frames(n=12, sensors=(1, 2)):
    rng = np.random.default_rng(0)
    S = len(sensors)
    p = np.array([0.4, 0.1, 0.2]) + rng.normal(0, 0.01, (S, n, 3))
    q = frames.rotvec_to_quat(rng.normal(0, 0.5, (S * n, 3))).reshape(S, n, 4)
    err = np.zeros((S, n), np.uint8)
    err[0, 3] = ord("u")
    rep = np.zeros(n, np.int64)
    rep[5] = 1
    return TrackerFrames(
        np.arange(n, dtype=np.int64) + (np.arange(n) > 6),
        tuple(sensors),
        p,
        q,
        err,
        rep,
        240.0,
        host_time=1.7e9 + np.arange(n) * 1e-4,
    )


def _text(writer, **kw) -> bytes:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "x"
        writer(p, _frames(), **kw)
        return p.read_bytes()


BASES = {
    "binary": binary_bytes(_frames()) + binary_bytes(_frames(), output_list=(2, 4, 1)),
    "ascii": _text(write_ascii),
    "fieldtrip": _text(write_fieldtrip_csv, orientation="euler"),
    "corpus": _text(write_corpus_csv),
}

edits = st.lists(
    st.tuples(
        st.floats(0, 1),
        st.sampled_from(["insert", "delete", "overwrite"]),
        st.binary(min_size=1, max_size=12),
    ),
    max_size=6,
)


def mutate(base: bytes, ops) -> bytes:
    b = bytearray(base)
    for where, kind, blob in ops:
        i = int(where * len(b))
        if kind == "insert":
            b[i:i] = blob
        elif kind == "delete":
            del b[i : i + len(blob)]
        else:
            b[i : i + len(blob)] = blob
    return bytes(b)


def _read(data: bytes, **kw) -> None:
    try:
        demos = read_bytes(data, name="fuzz", **kw)
    except InputError:
        return
    for d in demos:  # what comes out is well formed
        assert d.position.shape == (d.n, 3) and d.quaternion.shape == (d.n, 4)
        assert np.isfinite(d.position).all() and np.isfinite(d.quaternion).all()
        assert np.all(np.diff(d.frame) > 0)
        assert np.allclose(np.linalg.norm(d.quaternion, axis=1), 1.0, atol=1e-6)


FUZZ = settings(
    database=None,
    max_examples=N_EACH,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@FUZZ
@given(ops=edits, fmt=st.sampled_from([None, "binary"]))
def test_fuzz_binary(ops, fmt):
    _read(mutate(BASES["binary"], ops), format=fmt)


@FUZZ
@given(ops=edits, fmt=st.sampled_from([None, "ascii"]))
def test_fuzz_ascii(ops, fmt):
    _read(mutate(BASES["ascii"], ops), format=fmt)


@FUZZ
@given(ops=edits, strict=st.booleans())
def test_fuzz_fieldtrip_csv(ops, strict):
    _read(mutate(BASES["fieldtrip"], ops), format="csv", strict=strict)


@FUZZ
@given(ops=edits)
def test_fuzz_corpus_csv(ops):
    _read(mutate(BASES["corpus"], ops), format="csv")


@FUZZ
@given(
    data=st.binary(max_size=300) | st.text(max_size=200).map(str.encode),
    fmt=st.sampled_from([None, "binary", "ascii", "csv"]),
)
def test_fuzz_arbitrary_bytes(data, fmt):
    _read(data, format=fmt)


def test_bases_are_valid_recordings():
    # the fuzzing starts from real recordings: each base alone parses with its dirt reported
    for name, base in BASES.items():
        demos = read_bytes(base, name=name, units="in" if name != "fieldtrip" else None)
        assert [d.sensor for d in demos] == [1, 2], name
    assert io  # keep import for readers of this file
