"""``csv_text`` formats column by column (issue 23: 180k cells of ``cloc bode``): the text must
be byte-identical to formatting every cell with ``format_value`` through ``csv.writer``, the
way it was written before; and ``repr`` of a float is the shortest round-trip text."""

from __future__ import annotations

import csv
import io
import math
import random
import struct

import numpy as np
import pytest

from cloc_cli.io.artifacts import csv_text, format_value


def _cell_by_cell(columns, rows) -> str:
    """The reference: every cell through ``format_value``, one row at a time."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        if isinstance(row, dict):
            row = [row.get(c) for c in columns]
        writer.writerow([format_value(v) for v in row])
    return buf.getvalue()


def _random_doubles(rng: random.Random, n: int) -> list[float]:
    """Doubles from every part of the range: random bit patterns (all exponents, subnormals,
    NaN payloads, infinities), decimal-looking values and values near powers of ten."""
    out = []
    for _ in range(n):
        kind = rng.randrange(4)
        if kind == 0:
            out.append(struct.unpack("<d", struct.pack("<Q", rng.getrandbits(64)))[0])
        elif kind == 1:
            out.append(round(rng.uniform(-1e4, 1e4), rng.randrange(0, 12)))
        elif kind == 2:
            out.append(math.nextafter(10.0 ** rng.randrange(-320, 309), rng.choice((0, math.inf))))
        else:
            out.append(rng.gauss(0, 1) * 10.0 ** rng.randrange(-20, 20))
    return out + [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1.7976931348623157e308,
                  1e16, 1e-5, 0.1, 123456789012345678.0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_float_columns_byte_identical_to_cell_by_cell(seed):
    rng = random.Random(seed)
    values = _random_doubles(rng, 20_000)
    # a float column with None cells, a second float column, an int, a str, a bool column
    rows = [(v, None if i % 7 == 0 else -v, i, f"s{i % 3}", i % 2 == 0)
            for i, v in enumerate(values)]
    columns = ("a", "b", "n", "s", "flag")
    text = csv_text(columns, rows)
    assert text == _cell_by_cell(columns, rows)
    # every finite cell is the shortest text that reads back as the same double
    for cell, v in zip((line.split(",")[0] for line in text.splitlines()[1:]), values,
                       strict=True):
        if math.isfinite(v):
            assert cell == repr(v) and float(cell) == v
        else:
            assert cell == ""


def test_mixed_types_mappings_and_batches(monkeypatch):
    import cloc_cli.io.artifacts as art

    monkeypatch.setattr(art, "_CSV_BATCH", 3)  # several batches, a short last one
    rows = [
        {"x": 1.5, "y": np.float64(0.1), "z": "a,b"},  # numpy scalar and a quoted string
        {"x": np.int64(3), "y": True, "z": None},
        {"x": math.nan, "y": np.bool_(False), "z": 'say "hi"'},
        {"x": 2, "y": -math.inf, "z": 7},
        {"x": None, "y": 1e300, "z": ""},
        {"x": np.float32(0.25), "y": 0, "z": "z"},
        {"x": 4.0, "y": 1.0, "z": "w"},
    ]
    columns = ("x", "y", "z")
    assert csv_text(columns, rows) == _cell_by_cell(columns, rows)
    # cells csv quotes (delimiter, quote, line breaks) in a batch of otherwise plain cells
    for special in ("a,b", 'q"q', "l\nl", "c\rr", " lead", ""):
        plain = [(float(i), f"s{i}", i) for i in range(10)] + [(1.0, special, 2)]
        assert csv_text(columns, plain) == _cell_by_cell(columns, plain), special
    # one column (a lone empty cell is quoted by csv), ragged and empty rows, iterators
    one = [("",), ("x",), (None,), (2.5,)]
    assert csv_text(("only",), one) == _cell_by_cell(("only",), one)
    seq = [(1.0, 2.0), (3.0,), (), (None, "q", 5)]
    assert csv_text(("p", "q"), seq) == _cell_by_cell(("p", "q"), seq)
    gen = (iter((float(i), i)) for i in range(5))
    assert csv_text(("p", "q"), gen) == _cell_by_cell(("p", "q"), [(float(i), i)
                                                                    for i in range(5)])


def test_bode_tables_byte_identical_to_cell_by_cell():
    from cloc_cli.api.bode import bode
    from tests.conftest import PAPER_SPECS, PLANT

    result = bode([PAPER_SPECS[3]], plant=PLANT, points=200)
    for name, t in result.tables().items():
        rows = list(t.rows)
        assert csv_text(t.columns, rows) == _cell_by_cell(t.columns, rows), name
