"""The case file's reference, generated from its pydantic schema: `sphfem schema` (the
JSON Schema, for editors) and `sphfem schema --markdown` (docs/cases.md)."""

import json
import re
import types
import typing
from pathlib import Path

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from sphfem.case import Case

UNIT = re.compile(r"\[([^\]\s][^\]]{0,12})\]")  # "inner length L [m]" -> "m"


def json_schema() -> str:
    return json.dumps(Case.model_json_schema(), indent=2)


def _models(annotation) -> list[type[BaseModel]]:
    """The case tables (pydantic models) inside a field's annotation."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models(a)]


def _type_text(annotation) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _type_text(args[0])
    if origin in (typing.Union, types.UnionType):
        parts = [_type_text(a) for a in args if a is not type(None)]
        return " or ".join(dict.fromkeys(parts))
    if origin is typing.Literal:
        return "string"
    if origin is tuple:
        return "[x, y]" if len(args) == 2 else "array"
    if origin is dict:
        return f"table of name = {_type_text(args[1])}"
    if origin is list:
        inner = _type_text(args[0])
        return "array of tables" if inner == "table" else f"array of {inner}"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    return {bool: "boolean", int: "integer", float: "number", str: "string", Path: "path"}.get(
        annotation, str(annotation)
    )


def _allowed(field) -> str:
    ann = field.annotation
    literals = [
        a
        for arg in (ann, *typing.get_args(ann))
        if typing.get_origin(arg) is typing.Literal
        for a in typing.get_args(arg)
    ]
    if literals:
        return ", ".join(f'"{v}"' for v in literals)
    low = high = ""
    for m in field.metadata:
        for name, sign in (("gt", ">"), ("ge", ">=")):
            if getattr(m, name, None) is not None:
                low = f"{sign} {getattr(m, name):g}"
        for name, sign in (("lt", "<"), ("le", "<=")):
            if getattr(m, name, None) is not None:
                high = f"{sign} {getattr(m, name):g}"
        if getattr(m, "pattern", None):
            return f"a name: letters, digits, _ (`{m.pattern}`)"
    return " and ".join(p for p in (low, high) if p)


def _default(field) -> str:
    if field.is_required():
        return "required"
    if field.default_factory is not None:
        return "empty"
    value = field.default
    if value is None or value is PydanticUndefined:
        return "see meaning"
    if isinstance(value, BaseModel):
        return "its defaults"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{value:g}"


def _sections(model, path, out):
    """Each table's TOML paths, in the order a case file reads them."""
    out.setdefault(model, [])
    if path not in out[model]:
        out[model].append(path)
    for name, field in model.model_fields.items():
        for sub in _models(field.annotation):
            many = typing.get_origin(field.annotation) is list
            _sections(sub, f"{path}.{name}" + ("[]" if many else ""), out)
    return out


def cases_markdown() -> str:
    """docs/cases.md: every field of a case file with its type, unit, default, allowed
    range and meaning."""
    lines = [
        "# Case files: every field",
        "",
        "Generated from the case schema by `sphfem schema --markdown` (a test checks that",
        "this page is what the schema gives); `sphfem schema` prints the JSON Schema for",
        "editors. A case is a TOML file; every field is checked before any work starts, and an",
        "unknown key or a value outside its range is an error naming the field. Units are SI.",
        "`[]` marks an array of tables (`[[solids]]`); `--set` reaches a field by its dotted",
        "path with indices (`--set solids.0.material.young=1e9`).",
    ]
    for model, paths in _sections(Case, "", {}).items():
        title = ", ".join(f"`{p.lstrip('.')}`" for p in paths) if paths != [""] else "the case"
        kind = model.model_fields.get("type")
        if kind is not None:  # one of a union told apart by its type
            title += f' with type = "{typing.get_args(kind.annotation)[0]}"'
        doc = (model.__doc__ or "").strip().splitlines()
        lines += ["", f"## {title}", ""]
        if doc and model is not Case:
            lines += [" ".join(d.strip() for d in doc), ""]
        lines += [
            "| field | type | unit | default | allowed | meaning |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for name, field in model.model_fields.items():
            text = field.description or ""
            unit = UNIT.search(text)
            cells = [
                f"`{name}`",
                _type_text(field.annotation),
                unit.group(1) if unit else "",
                _default(field),
                _allowed(field),
                text.replace("|", "\\|"),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
