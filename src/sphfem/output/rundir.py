"""The run folder: what is in it, and refusing to overwrite a finished run."""

import functools
import json
import os
import shutil
import socket
import subprocess
from pathlib import Path

import tomli_w

from sphfem.output.files import write_whole

STATUS = "status.json"


class RunFolderError(RuntimeError):
    pass


def read_status(folder: Path) -> dict | None:
    """The folder's status.json; a run that says it is running but whose process on this
    machine no longer exists (killed outright: SIGKILL, the out-of-memory killer, a power
    cut) reads as state "killed"."""
    f = Path(folder) / STATUS
    if not f.exists():
        return None
    status = json.loads(f.read_text(encoding="utf-8"))
    if status.get("state") == "running" and status.get("host") == socket.gethostname():
        if not _alive(status.get("pid")):
            status = status | {"state": "killed", "message": "its process no longer exists"}
    return status


def _alive(pid) -> bool:
    if not isinstance(pid, int):
        return True  # written before status.json named its process: cannot tell
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@functools.cache
def code_version() -> str:
    """sphfem's version, and where its source is a git checkout the commit it is at
    (with "+changes" when the checkout differs from it): what made a run's numbers."""
    from sphfem import __version__

    here = Path(__file__).resolve().parent
    try:
        git = ["git", "-C", str(here)]
        commit = subprocess.run(
            [*git, "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=5
        )
        if commit.returncode != 0:
            return __version__
        dirty = subprocess.run(
            [*git, "status", "--porcelain", "--untracked-files=no", "--", str(here.parent)],
            capture_output=True, text=True, timeout=5,
        )  # fmt: skip
        changes = "+changes" if dirty.stdout.strip() else ""
        return f"{__version__} ({commit.stdout.strip()}{changes})"
    except (OSError, subprocess.SubprocessError):
        return __version__


def write_status(folder: Path, **status):
    """Write status.json whole or not at all (a sweep's progress table reads it); a
    running run's status names its process (see `read_status`); every status names the
    code that wrote it (`code_version`)."""
    status = {**status, "code": code_version()}
    if status.get("state") == "running":
        status = {**status, "pid": os.getpid(), "host": socket.gethostname()}
    write_whole(Path(folder) / STATUS, json.dumps(status, indent=2) + "\n")


def check_folder(folder: Path, resolved_case: dict, force: bool, resume: bool):
    """Raise RunFolderError if the folder may not be used as asked; changes nothing."""
    folder = Path(folder)
    status = read_status(folder)
    has_content = folder.exists() and any(folder.iterdir())
    if resume:
        if status is None or not (folder / "checkpoint.h5").exists():
            raise RunFolderError(
                f"{folder}: no checkpoint to resume from (start the run again with --force)"
            )
        if status.get("state") == "finished":
            raise RunFolderError(f"{folder}: the run is finished; nothing to resume")
        old = tomllib_load(folder / "case.toml")
        if old != _normalised(resolved_case):
            raise RunFolderError(
                f"{folder}: case differs from the one the checkpoint was made with"
            )
        return
    if has_content and not force:
        what = f"a {status['state']} run" if status else "files"
        resumable = (folder / "checkpoint.h5").exists() and (status or {}).get(
            "state"
        ) != "finished"
        hint = " (or --resume to continue it)" if resumable else ""
        raise RunFolderError(f"{folder} already holds {what}; use --force to overwrite{hint}")


def prepare(folder: Path, resolved_case: dict, force: bool, resume: bool) -> Path:
    """Create or reuse the run folder; never overwrite results unless forced."""
    folder = Path(folder)
    check_folder(folder, resolved_case, force, resume)
    if resume:
        return folder
    if folder.exists() and any(folder.iterdir()):
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.toml").write_text(tomli_w.dumps(_normalised(resolved_case)), encoding="utf-8")
    return folder


def _normalised(data: dict) -> dict:
    import tomllib

    return tomllib.loads(tomli_w.dumps(data))


def tomllib_load(path: Path) -> dict:
    import tomllib

    return tomllib.loads(Path(path).read_text(encoding="utf-8"))
