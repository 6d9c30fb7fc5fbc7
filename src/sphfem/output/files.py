"""Files written whole or not at all."""

from pathlib import Path


def write_whole(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file beside it, moved over it once
    complete: a run stopped while writing (killed, out of disk space) leaves the old file
    as it was, and a reader never sees half of one."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8", newline="")  # the text as given
    except BaseException:
        tmp.unlink(missing_ok=True)  # gives back the space a full disk needs
        raise
    tmp.replace(path)
