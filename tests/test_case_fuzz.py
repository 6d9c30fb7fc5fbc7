"""Bad case files, fuzzed: hypothesis mutates every example (a value of the wrong type,
NaN, inf, negative, zero, huge or tiny; a key removed or unknown; a table replaced by a
list or a number; the TOML text broken; the record file given bad rows). Each result is
either a case that validates, passes the size check and builds its simulation, or a
CaseError whose text names the field (or, for broken TOML, the line), never another
exception. 7 examples x 150 mutations + 50 record files = 1,100 cases, derandomised."""

import math
import shutil
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphfem import Simulation, load_case
from sphfem.case import CaseError
from sphfem.estimate import check_fits

EXAMPLES = Path(__file__).parent.parent / "examples"
NAMES = sorted(p.stem for p in EXAMPLES.glob("*.toml"))
PER_EXAMPLE = 150
RECORDS = 50

WEIRD = [math.nan, math.inf, -math.inf, -1.0, 0.0, 0, -3, 1e300, 1e-300, -1e-300,
         "text", "", True, [], [1.0], [math.nan, 1.0], {}, {"a": 1}]  # fmt: skip
FUZZ = settings(max_examples=PER_EXAMPLE, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))  # fmt: skip


def leaves(data, path=()):
    """Every (path, value) of the nested data, tables and arrays included."""
    yield path, data
    if isinstance(data, dict):
        for k, v in data.items():
            yield from leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from leaves(v, (*path, i))


def replaced(data, path, value=None, delete=False):
    """A copy of data with the item at path replaced by value (or deleted)."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(data, dict):
        out = dict(data)
        if delete and not rest:
            out.pop(head, None)
        else:
            out[head] = replaced(data.get(head), rest, value, delete)
        return out
    out = list(data)
    if delete and not rest:
        out.pop(head)
    else:
        out[head] = replaced(data[head], rest, value, delete)
    return out


@st.composite
def mutations(draw, data):
    """(new TOML text, the mutated path's names, what was done)."""
    paths = [p for p, _ in leaves(data) if p]
    kind = draw(st.sampled_from(["value", "value", "value", "delete", "unknown", "shape",
                                 "text"]))  # fmt: skip
    path = draw(st.sampled_from(paths))
    if kind == "text":
        text = tomli_w.dumps(data)
        at = draw(st.integers(0, len(text) - 1))
        junk = draw(st.sampled_from(["", "=", "[", "]", '"', "\n[[", "x = ", "\x00", "=="]))
        return text[:at] + junk + text[at + draw(st.integers(0, 3)) :], (), kind
    if kind == "value":
        new = replaced(data, path, draw(st.sampled_from(WEIRD)))
    elif kind == "delete":
        new = replaced(data, path, delete=True)
    elif kind == "unknown":
        tables = [p for p, v in leaves(data) if isinstance(v, dict)]
        path = (*draw(st.sampled_from(tables)), "no_such_key")
        new = replaced(data, path, 1.0)
    else:
        new = replaced(data, path, draw(st.sampled_from([[1.0, 2.0], 3.0, [{"a": 1}], "t"])))
    try:
        return tomli_w.dumps(new), path, kind
    except (TypeError, ValueError):  # NaN in a place TOML cannot hold, a None
        return tomli_w.dumps(data).replace(" = ", " = = ", 1), (), "text"


def names_of(path) -> list[str]:
    """What an error may call the item at `path`: its key, or the table that holds it
    as the error locations write it (solids[0]); a change that breaks a rule between
    fields (a point no longer on its plate) is named by that table."""
    item = list(path)
    while item and isinstance(item[-1], int):  # an array's element: the array
        item.pop()
    table = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in item[:-1])
    return [str(item[-1]), *([table.lstrip(".")] if table else [])]


def outcome(case_file: Path, path, kind):
    """Load, check and build the case; assert that whatever fails is a CaseError that
    names what was changed."""
    try:
        case = load_case(case_file)
        check_fits(case)
        case.warnings()
    except CaseError as exc:
        text = str(exc)
        if kind == "text" or not path:
            assert "not valid TOML" in text or "invalid case" in text, text
            return "error"
        assert any(name in text for name in names_of(path)), (path, text)
        return "error"
    Simulation(case)  # a case that validates also builds
    return "valid"


@pytest.mark.parametrize("name", NAMES)
def test_every_mutated_example_is_a_case_or_names_its_field(name, tmp_path_factory):
    data = tomllib.loads((EXAMPLES / f"{name}.toml").read_text(encoding="utf-8"))
    folder = tmp_path_factory.mktemp(name)
    if (EXAMPLES / "data").exists():
        shutil.copytree(EXAMPLES / "data", folder / "data")
    seen = {"valid": 0, "error": 0}

    @FUZZ
    @given(mutations(data))
    def fuzz(mutation):
        text, path, kind = mutation
        f = folder / "case.toml"
        f.write_text(text, encoding="utf-8")
        seen[outcome(f, path, kind)] += 1

    fuzz()
    print(name, seen)
    assert seen["error"] > PER_EXAMPLE // 3  # the mutations mostly break the case


BAD_ROWS = ["0.0 0.1\nabc def\n", "0.0\n0.1\n", "", "0.0 nan\n0.1 0.2\n", "0.1 0.0\n0.0 0.1\n",
            "0.0 0.0\n", "0.0 inf\n1.0 0.0\n", "0.0 0.0 0.0\n1.0", "# only a comment\n",
            "0.0 0.0\n0.0 0.1\n"]  # fmt: skip


@settings(max_examples=RECORDS, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(st.lists(st.sampled_from(BAD_ROWS), min_size=1, max_size=3), st.booleans())
def test_a_record_file_with_bad_rows_is_named(tmp_path_factory, rows, keep_good):
    """The rolling tank's roll record with bad rows mixed in (text, one column, empty,
    NaN, time going back, one row, inf, a ragged row): a case or an error naming the
    record's field."""
    folder = tmp_path_factory.mktemp("record")
    shutil.copy(EXAMPLES / "rolling_tank.toml", folder / "case.toml")
    (folder / "data").mkdir()
    good = (EXAMPLES / "data" / "idelsohn2008_rolling_tank_roll_angle.dat").read_text()
    text = (good if keep_good else "") + "".join(rows)
    (folder / "data" / "idelsohn2008_rolling_tank_roll_angle.dat").write_text(text)
    outcome(folder / "case.toml", ("motion", "roll", "file"), "value")
