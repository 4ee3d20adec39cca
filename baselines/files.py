"""Output files written atomically, and output paths checked before the work starts.

Every file the command line writes goes through ``atomic_write``: the bytes go to a temporary
file in the destination's folder, which then replaces the destination (``os.replace``), so a
write cut short (a full disk, ``ulimit -f``, Ctrl-C) leaves the previous file intact and never
a truncated one. ``check_output_path`` and ``check_output_dir`` run first, so a missing folder,
a wrong suffix or a folder that refuses new files (a read-only mount, /proc, /sys) is named at
second 0, not after a solve or a rendered episode.
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np


class OutputPathError(ValueError):
    """An output path cannot be written: missing folder, a folder where a file is wanted, a
    wrong suffix, or no permission."""


def check_output_path(path: str | Path, suffixes: tuple[str, ...] = (),
                      what: str = "output") -> Path:
    """``path`` as a ``Path`` if a file can be written there; ``OutputPathError`` otherwise
    (a wrong suffix, a folder at ``path``, a missing folder, or a folder that refuses new
    files: ``check_writable_folder``).

    ``suffixes``: the accepted file suffixes (e.g. ``(".npz",)``); the path must end in one of
    them (nothing is appended or renamed silently).
    """
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputPathError(f"{what} {p} must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise OutputPathError(f"{what} {p} is a folder, not a file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"{what} {p}: folder {parent} does not exist")
    check_writable_folder(parent, what=f"{what} {p}")
    return p


def check_output_dir(path: str | Path, what: str = "output folder",
                     parents: bool = False) -> Path:
    """``path`` as a ``Path`` if it is or can be made a folder: it is a writable folder, or
    its parent is one (``parents``: its nearest existing ancestor is, the missing folders
    between are to be made with ``mkdir(parents=True)``). ``OutputPathError`` otherwise (a
    file at ``path`` or on the way, a missing parent, a folder that refuses new files)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{what} {p} exists and is not a folder")
    if p.is_dir():
        check_writable_folder(p, what=f"{what} {p}")
        return p
    parent = p.parent if str(p.parent) else Path(".")
    if parents:
        parent = _nearest_existing(p)
        if not parent.is_dir():
            raise OutputPathError(f"{what} {p}: {parent} is a file, not a folder")
    elif not parent.is_dir():
        raise OutputPathError(f"{what} {p}: folder {parent} does not exist")
    check_writable_folder(parent, what=f"{what} {p}")
    return p


def _nearest_existing(path: Path) -> Path:
    """The first of ``path``'s ancestors (nearest first) that exists; ``.`` at the latest."""
    for ancestor in path.parents:
        if ancestor.exists():
            return ancestor
    return Path(".")


def check_writable_folder(folder: str | Path, what: str = "output folder") -> Path:
    """``folder`` if a file can be made in it, probed by creating and removing a temporary
    file there: permission bits cannot tell (root passes ``os.access`` on a read-only file
    system or bind mount, and /proc or /sys refuse new files whatever the bits say).
    ``OutputPathError`` naming ``what``, the folder and the cause otherwise."""
    folder = Path(folder)
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputPathError(f"{what}: folder {folder} is not writable "
                              f"({_refusal(exc)})") from exc
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return folder


def _refusal(exc: OSError) -> str:
    """Why a folder refused a new file, in lower case ("read-only file system")."""
    if exc.errno == errno.ENOENT:  # the folder exists: a pseudo file system (/proc)
        return "it accepts no new files"
    return (exc.strerror or str(exc)).lower()


def claim_output_dir(out_dir: str | Path, files: tuple[str, ...], holds: str,
                     overwrite: bool = False, parents: bool = True) -> Path:
    """The output folder ``out_dir``, made if needed (``parents``: with its missing parent
    folders, as long as the nearest existing one is writable). One that already holds any of
    ``files`` (an earlier ``holds``, e.g. "a training run") is refused with an
    ``OutputPathError`` unless ``overwrite``, which removes those files first: a new run
    never mixes with an old one's. ``OutputPathError`` too where ``check_output_dir``
    refuses the folder."""
    out = check_output_dir(out_dir, what="--out", parents=parents)
    present = [name for name in files if (out / name).exists()]
    if present and not overwrite:
        raise OutputPathError(f"--out {out} already holds {holds} ({', '.join(present)}); pass "
                              "--overwrite to replace it, or choose another folder")
    for name in present:
        path = out / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    try:
        out.mkdir(parents=parents, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"--out {out}: cannot make the folder "
                              f"({_refusal(exc)})") from exc
    return out


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "wb") -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; on success it replaces ``path``,
    on any error it is removed and ``path`` is left as it was."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                               dir=target.parent if str(target.parent) else ".")
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        _as_if_opened(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _as_if_opened(tmp: str) -> None:
    """Give a ``mkstemp`` file (0600) the permissions ``open(path, "w")`` would have given
    it: 0666 less the process's umask (read with the only API there is, set-and-restore)."""
    umask = os.umask(0o022)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """``data`` to ``path`` atomically; a failed write (full disk, file size limit) is an
    ``OutputPathError`` saying that the previous file is unchanged."""
    try:
        with atomic_write(path, "wb") as f:
            f.write(data)
    except OSError as exc:
        raise OutputPathError(f"cannot write {path}: {exc.strerror or exc}; any previous file "
                              "there is unchanged") from exc
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def write_npy(path: str | Path, array: np.ndarray) -> Path:
    """``np.save`` to exactly ``path`` (no ``.npy`` appended), atomically."""
    buffer = io.BytesIO()
    np.save(buffer, np.asarray(array), allow_pickle=False)
    return write_bytes(path, buffer.getvalue())


def write_npz(path: str | Path, **arrays: Any) -> Path:
    """``np.savez_compressed`` to exactly ``path`` (no ``.npz`` appended), atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return write_bytes(path, buffer.getvalue())


def write_with(path: str | Path, writer: Callable[[Path], Any]) -> Path:
    """Atomically write ``path`` with a function that can only write to a file name
    (``writer(tmp_path)``, e.g. a library's ``save``): it writes a temporary file in the same
    folder with the same suffix, which then replaces ``path``."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix,
                               dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    try:
        writer(Path(tmp))
        _as_if_opened(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return target


def json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinite float replaced by ``None`` (JSON ``null``) and
    numpy scalars and arrays made plain: strict JSON parsers reject ``NaN``/``Infinity``."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: str | Path, payload: Any) -> Path:
    """Strict JSON (non-finite numbers as ``null``, see ``json_safe``), atomically."""
    return write_text(path, json.dumps(json_safe(payload), indent=2, allow_nan=False) + "\n")


def describe_file(path: str | Path) -> str:
    """What a file is, from its first bytes, for error messages ("a text file", "a zip
    archive (an .npz or a saved SB3 model)", ...)."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(512)
    except OSError as exc:
        return f"unreadable: {exc.strerror}"
    if not head:
        return "an empty file"
    if head.startswith(b"PK\x03\x04"):
        return "a zip archive (an .npz or a saved SB3 model)"
    if head.startswith(b"\x93NUMPY"):
        return "a .npy array"
    if head[:1] == b"\x80":
        return "pickled Python data"
    if head.startswith(b"\x7fELF"):
        return "a compiled library"
    if head.startswith(b"solid") or head[:80].isascii() and b"facet normal" in head:
        return "an ASCII STL mesh"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "a binary file"
    return "a text file"
