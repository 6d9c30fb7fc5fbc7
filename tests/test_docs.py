"""The documentation stands alone and says what the code does: the README's size and
links, docs/cases.md against the case schema, the JSON Schema, the examples."""

import json
import re
import tomllib
from pathlib import Path

from typer.testing import CliRunner

from sphfem import load_case
from sphfem.case import Case, case_from_dict
from sphfem.casedoc import _sections, cases_markdown
from sphfem.cli import app
from sphfem.examples import copy_example, list_examples

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)")
# a commit hash: 7-40 hex digits with both a letter and a digit (not a number like 1e11)
HASH = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")


def test_readme_is_short_and_without_history():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text) <= 15_000, len(text)
    assert HASH.findall(text) == []


def test_every_link_resolves_and_no_page_points_outside_the_project():
    for page in DOCS:
        text = page.read_text(encoding="utf-8")
        assert "../shared" not in text, page.name
        for target in LINK.findall(text):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name}: {target}"


def test_cases_page_is_what_the_schema_gives():
    committed = (ROOT / "docs" / "cases.md").read_text(encoding="utf-8")
    assert committed == cases_markdown(), "regenerate: sphfem schema --markdown > docs/cases.md"


def test_every_case_field_is_described():
    missing = [
        f"{model.__name__}.{name}"
        for model in _sections(Case, "", {})
        for name, field in model.model_fields.items()
        if not field.description
    ]
    assert missing == []


def test_schema_command_prints_the_json_schema():
    res = CliRunner().invoke(app, ["schema"])
    assert res.exit_code == 0
    schema = json.loads(res.output)
    assert {"tank", "end_time", "solids"} <= set(schema["properties"])
    assert schema["required"] == ["end_time", "tank"]


def test_examples_are_listed_and_copied_out_ready_to_run(tmp_path):
    names = {ex.name: ex.summary for ex in list_examples()}
    assert {"headline_baffle", "headline_tank", "rolling_tank"} <= set(names)
    assert all(names.values())
    res = CliRunner().invoke(app, ["examples"])
    assert res.exit_code == 0 and "headline_baffle" in res.output
    written = copy_example("rolling_tank", tmp_path)
    assert [p.relative_to(tmp_path).as_posix() for p in written] == [
        "rolling_tank.toml",
        "data/idelsohn2008_rolling_tank_roll_angle.dat",
    ]
    case = load_case(written[0])  # its record is found next to it
    assert case.motion.roll.signal.file == written[1].resolve()
    original = tomllib.loads((ROOT / "examples" / "rolling_tank.toml").read_text())
    assert tomllib.loads(written[0].read_text()) == original
    res = CliRunner().invoke(app, ["examples", "rolling_tank", "--to", str(tmp_path)])
    assert res.exit_code == 2 and "not overwritten" in res.output


def test_the_readme_case_file_is_a_valid_case():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("```toml\n")[1].split("```")[0]
    case = case_from_dict(tomllib.loads(block))
    assert case.solids[0].material.young == 1e8 and case.shifting == "delta_plus"
