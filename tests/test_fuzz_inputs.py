"""Property-based fuzzing of the readers of user files: tracks CSV, model card, scene card.

Each reader, given anything (random bytes, a truncated valid file, a valid
file with a value replaced by a random one — non-finite and extreme numbers
included — or with a column duplicated or missing), either succeeds or
raises the project's one-line input error :class:`VidaInputError`; never
another exception.  The runs are derandomised (a fixed seed) and bounded, so
they are reproducible and take seconds.
"""
from __future__ import annotations

import atexit
import math
import re
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vida_bayes._errors import VidaInputError
from vida_bayes.cards import load_card
from vida_bayes.synthesis._card import load_scene_card
from vida_bayes.synthesis.scenes import SCENES
from vida_bayes.tracks_io import read_signal, read_table

ROOT = Path(__file__).resolve().parents[1]
CARD_TEXT = (ROOT / "models" / "generic_oscillator.toml").read_text()
SCENE_TEXT = {name: (ROOT / "models" / "scenes" / f"{name}.toml").read_text() for name in SCENES}

FUZZ = settings(max_examples=100, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

_TMP = Path(tempfile.mkdtemp(prefix="vida-fuzz-"))
atexit.register(shutil.rmtree, _TMP, True)


def _write(data: bytes | str, name: str) -> Path:
    p = _TMP / name
    p.write_bytes(data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data)
    return p


def _one_line_error_or_success(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except VidaInputError as exc:
        assert str(exc).strip(), "an input error must say what is wrong"
        return None


# -- strategies ------------------------------------------------------------------------------------
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-320, 1e308, -1e308, 1e300, 1e-300, 2.0 ** 1023]),
    st.integers(min_value=-(2 ** 70), max_value=2 ** 70),
    st.sampled_from([10 ** 400, -(10 ** 400)]),
)


def _csv_number(v) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    return repr(v)


def _toml_literal(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    return str(v)


toml_values = st.one_of(
    numbers.map(_toml_literal),
    st.sampled_from(['"text"', "true", "false", "[]", "[1, 2]", "{}", '""', "[nan, inf]", "-1", "0"]),
)


def _tracks_text(n_rows, header, cells) -> str:
    lines = [",".join(header)]
    for i in range(n_rows):
        lines.append(",".join(cells(i, j) for j in range(len(header))))
    return "\n".join(lines) + "\n"


# -- tracks CSV ------------------------------------------------------------------------------------
@FUZZ
@given(st.binary(max_size=2000))
def test_tracks_reader_random_bytes(data):
    _one_line_error_or_success(read_signal, _write(data, "bytes.csv"))


VALID_TRACKS = _tracks_text(400, ["t", "x0", "y0", "ok0", "quality0"],
                            lambda i, j: [f"{i / 10:.1f}", f"{math.sin(i / 3.0) + 0.1 * math.cos(i * 1.7):.6f}",
                                          "0", "1", "0.9"][j])


@FUZZ
@given(st.integers(min_value=0, max_value=len(VALID_TRACKS)))
def test_tracks_reader_truncated(cut):
    _one_line_error_or_success(read_signal, _write(VALID_TRACKS[:cut], "cut.csv"))


@FUZZ
@given(st.lists(st.tuples(st.integers(0, 399), st.integers(0, 4), numbers), min_size=1, max_size=20),
       st.sampled_from([None, "x0", "y0", "angle", "t", "ok0", "quality0"]), st.sampled_from([None, 10.0, 1e-300]))
def test_tracks_reader_random_numbers(edits, column, fps):
    rows = [line.split(",") for line in VALID_TRACKS.splitlines()]
    for i, j, v in edits:
        rows[i + 1][j] = _csv_number(v)
    text = "\n".join(",".join(r) for r in rows) + "\n"
    _one_line_error_or_success(read_signal, _write(text, "numbers.csv"), column=column, fps=fps)


@FUZZ
@given(st.lists(st.sampled_from(["t", "x0", "y0", "ok0", "quality0", "angle", "x1", "ok1", ""]), min_size=0, max_size=8),
       st.integers(0, 30), st.sampled_from([None, "x0", "angle", "x1"]))
def test_tracks_reader_duplicated_and_missing_columns(header, n_rows, column):
    text = _tracks_text(n_rows, header, lambda i, j: f"{i / 10:.1f}" if header[j] == "t" else
                        ("1" if header[j].startswith("ok") else f"{math.sin(i + j):.4f}"))
    _one_line_error_or_success(read_signal, _write(text, "columns.csv"), column=column)


cell_texts = st.one_of(numbers.map(_csv_number), st.sampled_from(["", " ", " 1.5", "2 ", "1_000", "+3", ".5", "-inf", "NaN"]))


@FUZZ
@given(st.lists(st.lists(cell_texts, min_size=3, max_size=3), min_size=1, max_size=30))
def test_tracks_table_parses_every_cell_as_float_does(rows):
    """Every cell is read as ``float`` reads it (blank cells NaN, whitespace ignored), or the reader's error."""
    text = "t,x0,ok0\n" + "\n".join(",".join(r) for r in rows) + "\n"
    table = _one_line_error_or_success(read_table, _write(text, "cells.csv"))
    if table is None:
        return
    for j, h in enumerate(["t", "x0", "ok0"]):
        expect = [float(r[j].strip()) if r[j].strip() else math.nan for r in rows]
        assert [str(v) for v in table[h]] == [str(v) for v in expect]


# -- model card ------------------------------------------------------------------------------------
_ASSIGN = [m for m in re.finditer(r"(?m)^([a-z_0-9]+)\s*=\s*([^#\n]*?)\s*(#.*)?$", CARD_TEXT)]


def _load_card_text(text: str):
    return load_card(_write(text, "card.toml"))


def test_card_fuzz_base_card_is_valid():
    assert _load_card_text(CARD_TEXT).name == "generic_oscillator" and len(_ASSIGN) > 20


@FUZZ
@given(st.binary(max_size=2000))
def test_card_parser_random_bytes(data):
    _one_line_error_or_success(load_card, _write(data, "bytes.toml"))


@FUZZ
@given(st.integers(min_value=0, max_value=len(CARD_TEXT)))
def test_card_parser_truncated(cut):
    _one_line_error_or_success(_load_card_text, CARD_TEXT[:cut])


@FUZZ
@given(st.lists(st.tuples(st.integers(0, len(_ASSIGN) - 1), toml_values), min_size=1, max_size=4, unique_by=lambda e: e[0]))
def test_card_parser_random_values(edits):
    text = CARD_TEXT
    for k, literal in sorted(edits, key=lambda e: -_ASSIGN[e[0]].start(2)):
        m = _ASSIGN[k]
        text = text[:m.start(2)] + literal + text[m.end(2):]
    _one_line_error_or_success(_load_card_text, text)


@FUZZ
@given(st.integers(0, len(_ASSIGN) - 1), st.booleans())
def test_card_parser_missing_or_duplicated_key(k, duplicate):
    m = _ASSIGN[k]
    line = CARD_TEXT[m.start():m.end()]
    text = CARD_TEXT[:m.end()] + ("\n" + line if duplicate else "") + CARD_TEXT[m.end():]
    if not duplicate:
        text = CARD_TEXT[:m.start()] + CARD_TEXT[m.end():]
    _one_line_error_or_success(_load_card_text, text)


# -- scene cards -----------------------------------------------------------------------------------
def _load_scene_text(name: str, text: str):
    return load_scene_card(SCENES[name], _write(text, f"{name}_scene.toml"))


@FUZZ
@given(st.sampled_from(sorted(SCENES)), st.binary(max_size=1500))
def test_scene_card_parser_random_bytes(name, data):
    _one_line_error_or_success(load_scene_card, SCENES[name], _write(data, "bytes_scene.toml"))


@FUZZ
@given(st.sampled_from(sorted(SCENES)), st.integers(min_value=0, max_value=4000))
def test_scene_card_parser_truncated(name, cut):
    _one_line_error_or_success(_load_scene_text, name, SCENE_TEXT[name][:cut])


@FUZZ
@given(st.sampled_from(sorted(SCENES)), st.data())
def test_scene_card_parser_random_values(name, data):
    text = SCENE_TEXT[name]
    assigns = list(re.finditer(r"(?m)^([a-z_0-9]+)\s*=\s*([^#\n]*?)\s*(#.*)?$", text))
    assert assigns
    edits = data.draw(st.lists(st.tuples(st.integers(0, len(assigns) - 1), toml_values), min_size=1, max_size=3,
                               unique_by=lambda e: e[0]))
    for k, literal in sorted(edits, key=lambda e: -assigns[e[0]].start(2)):
        m = assigns[k]
        text = text[:m.start(2)] + literal + text[m.end(2):]
    _one_line_error_or_success(_load_scene_text, name, text)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_scene_card_shipped_defaults_load(name):
    assert _load_scene_text(name, SCENE_TEXT[name])["path"]


@pytest.mark.parametrize("value", ["1e+308", "100000000", "65", "1"])
def test_card_knot_count_out_of_range_is_one_line(value):
    """A knot count far beyond what a spectrum can use once made the card's coordinate names a list of
    1e308 strings (the process ran out of memory); it is now refused in one line, as is too small a count."""
    text = re.sub(r"(?m)^n_knots = 8", f"n_knots = {value}", CARD_TEXT)
    assert text != CARD_TEXT
    with pytest.raises(VidaInputError, match="n_knots: between 2 and 64"):
        _load_card_text(text)
