"""The example cases shipped with sphfem: `sphfem examples` lists them and copies one out,
with the record files it reads, to start a case of one's own from."""

import shutil
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path


@dataclass(frozen=True)
class Example:
    name: str
    path: Path
    summary: str  # the case file's first comment line


def examples_folder() -> Path:
    return Path(str(resources.files("sphfem") / "example_cases"))


def list_examples() -> list[Example]:
    out = []
    for path in sorted(examples_folder().glob("*.toml")):
        first = path.read_text(encoding="utf-8").splitlines()[0]
        out.append(Example(path.stem, path, first.lstrip("# ").strip()))
    return out


def _record_files(data) -> list[str]:
    """The `file` values of a case's tables (motion records), relative to the case."""
    if isinstance(data, dict):
        found = [v for k, v in data.items() if k == "file" and isinstance(v, str)]
        return found + [f for v in data.values() for f in _record_files(v)]
    if isinstance(data, list):
        return [f for v in data for f in _record_files(v)]
    return []


def copy_example(name: str, folder: Path) -> list[Path]:
    """Copy example `name` and the files it reads into `folder`; the paths written, the
    case file first. A file already there is not overwritten (FileExistsError)."""
    known = {ex.name: ex for ex in list_examples()}
    if name not in known:
        raise KeyError(f"no example {name!r}; the examples: {', '.join(known)}")
    src = known[name].path
    files = [src.name] + _record_files(tomllib.loads(src.read_text(encoding="utf-8")))
    targets = [Path(folder) / f for f in files]
    for t in targets:
        if t.exists():
            raise FileExistsError(f"{t} exists; not overwritten (choose another --to)")
    for f, t in zip(files, targets, strict=True):
        t.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src.parent / f, t)
    return targets
