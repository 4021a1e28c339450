"""Output files of the command line: checked before any work, written atomically.

Every ``--plot``, ``--csv``, ``--parquet``, model (``.pt``) and run-store
(``.sqlite``) path is checked when the arguments are parsed: a supported
extension, not a directory, an existing and writable parent directory; an
output directory (``train --plot DIR``) must be a directory or creatable in an
existing, writable parent. Files are written to a temporary file in the
same directory and renamed over the target, so an interrupted or failed
write (full disk, Ctrl-C) never leaves a partial file, and the temporary
file is removed on any failure. A file the user names is replaced if it
exists; the new file gets the permissions the umask gives a new file
(``0o666 & ~umask``), not the private 0600 of the temporary file. An output
may not be one of the command's inputs (:func:`check_not_input`).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from ._interrupt import TEMPORARY_FILES

__all__ = [
    "PLOT_SUFFIXES",
    "output_path",
    "output_dir",
    "check_output",
    "check_output_dir",
    "check_not_input",
    "write_atomic",
    "write_text_atomic",
]

#: Figure formats of matplotlib's Agg backend.
PLOT_SUFFIXES = (
    ".png",
    ".pdf",
    ".svg",
    ".svgz",
    ".eps",
    ".ps",
    ".jpg",
    ".jpeg",
    ".tif",
    ".tiff",
    ".webp",
)
SUFFIXES = {
    "plot": PLOT_SUFFIXES,
    "csv": (".csv",),
    "parquet": (".parquet", ".pq"),
    "model": (".pt",),
    "store": (".sqlite", ".sqlite3", ".db"),
}


def _probe(path: Path, what: str, where: Path) -> None:
    """A real write test in ``where`` (os.access says yes to root on a read-only fs)."""
    from physics import InputError

    try:
        fd, probe = tempfile.mkstemp(prefix=".bridgelife.", suffix=".probe", dir=where)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise InputError(
            f"{what} {str(path)!r}: cannot write in {str(where)!r}: {e.strerror}"
        ) from None


def check_output(path: Path, kind: str) -> Path:
    """``path`` if a ``kind`` file can be written there, else an InputError naming it."""
    from physics import InputError

    if not str(path) or str(path) == ".":
        raise InputError(f"{kind} file name is empty; give a file name (got {str(path)!r})")
    allowed = SUFFIXES[kind]
    if path.suffix.lower() not in allowed:
        raise InputError(
            f"{kind} file {str(path)!r} must end in {' / '.join(allowed)}"
            + (f", got {path.suffix!r}" if path.suffix else "")
        )
    if path.is_dir():
        raise InputError(f"{kind} file {str(path)!r} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{kind} file {str(path)!r}: directory {str(parent)!r} does not exist")
    try:  # a real write test (os.access says yes to root on a read-only file system)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise InputError(
            f"{kind} file {str(path)!r}: cannot write in {str(parent)!r}: {e.strerror}"
        ) from None
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{kind} file {str(path)!r} exists and is not writable")
    return path


def check_output_dir(path: Path, kind: str = "plot") -> Path:
    """``path`` if ``kind`` files can be written in it (created later if missing), else an
    InputError naming it."""
    from physics import InputError

    if path.exists() and not path.is_dir():
        raise InputError(f"{kind} directory {str(path)!r} exists and is not a directory")
    if path.is_dir():
        _probe(path, f"{kind} directory", path)
        return path
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(
            f"{kind} directory {str(path)!r}: directory {str(parent)!r} does not exist"
        )
    _probe(path, f"{kind} directory", parent)
    return path


def output_dir(kind: str = "plot") -> Callable[[str], Path]:
    """An argparse ``type`` that checks an output directory (see :func:`check_output_dir`)."""
    from physics.errors import InputError

    def convert(text: str) -> Path:
        try:
            return check_output_dir(Path(text), kind)
        except InputError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    convert.__name__ = f"{kind} directory"
    return convert

def check_not_input(output: Path, *inputs: Path | None, option: str = "output") -> Path:
    """``output`` unless it is the same file as one of ``inputs`` (writing it would destroy it)."""
    from physics import InputError

    out = Path(output)
    for i in inputs:
        if i is None:
            continue
        same = out.resolve() == Path(i).resolve()
        if not same and out.exists() and Path(i).exists():
            same = os.path.samefile(out, i)
        if same:
            raise InputError(
                f"{option} file {str(out)!r} is the input file {str(i)!r}; write elsewhere"
            )
    return out


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def output_path(kind: str) -> Callable[[str], Path]:
    """An argparse ``type`` that checks an output path of ``kind`` (a key of ``SUFFIXES``)."""
    from physics.errors import InputError

    def convert(text: str) -> Path:
        try:
            return check_output(Path(text), kind)
        except InputError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    convert.__name__ = f"{kind} file"
    return convert


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary file keeps ``path``'s suffix (writers that infer the format see
    the right one) and is removed if ``write`` fails or is interrupted.
    """
    from physics import InputError

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    TEMPORARY_FILES.add(tmp)  # removed too if Ctrl-C ends the process by force
    try:
        write(Path(tmp))
        # a file replaced keeps its permissions (a private file stays private)
        mode = os.stat(path).st_mode & 0o777 if path.is_file() else 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except OSError as e:
        raise InputError(f"cannot write {str(path)!r}: {e.strerror or e}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        TEMPORARY_FILES.discard(tmp)


def write_text_atomic(path: Path, text: str) -> None:
    """``text`` (UTF-8) written through :func:`write_atomic`."""
    write_atomic(Path(path), lambda p: p.write_text(text, encoding="utf-8"))


def check_replaceable(path: Path, option: str, is_ours: Callable[[Path], bool], what: str) -> None:
    """Refuse, before any work, to replace an existing file that this command did not write.

    ``is_ours(path)`` says whether the existing file is one of the command's own outputs
    (which a rerun replaces); anything else is left byte for byte untouched.
    """
    from physics import InputError

    path = Path(path)
    if path.exists() and not (path.is_file() and is_ours(path)):
        raise InputError(
            f"{option} {str(path)!r} exists and is not {what}; it was left untouched "
            f"(remove it or choose another path)"
        )

