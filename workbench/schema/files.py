"""Safe file operations for every writer: targets checked before work, temporary names beside
the target, fsync, durable rename, staged multi-file writes. Nothing here knows the schema."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import h5py


from ..errors import RailbenchInputError


def _nearest_existing(folder: Path) -> Path:
    a = folder
    while True:
        try:
            if a.exists():
                return a
        except OSError:
            return a
        if a.parent == a:
            return a
        a = a.parent


def check_writable_folder(folder: str | Path, field: str, value: object) -> Path:
    """Refuse (RailbenchInputError naming ``field`` and ``value``) unless files can be created in
    ``folder``: it exists as a folder, or its nearest existing ancestor is one, and a file can be
    created there (probed with an empty temporary file, removed at once; root ignores permission
    bits, so only a real try tells). Creates nothing that stays."""
    import tempfile
    folder = Path(folder) if str(folder) else Path(".")
    a = _nearest_existing(folder)
    if not a.is_dir():
        raise RailbenchInputError(field, str(value), "allowed: a path whose folders are folders",
                                  f"{a} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".railbench-write-test-", dir=a)
    except OSError as exc:
        raise RailbenchInputError(field, str(value), "allowed: a path in a folder you can write to",
                                  f"cannot create files in {a}: {exc.strerror or exc}") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return folder


def check_target(path: str | Path, overwrite: bool, field: str = "--out") -> Path:
    """Check an output file before any work: not an existing file unless ``overwrite``, not a
    folder, and in a folder that can be written (or created). Creates nothing; the writer creates
    missing folders when it writes."""
    path = Path(path)
    if path.is_dir():
        raise RailbenchInputError(field, str(path), "must be a file name, not a folder")
    if path.exists() and not overwrite:
        raise RailbenchInputError(field, str(path), "file exists; pass --overwrite to replace it")
    check_writable_folder(path.parent, field, path)
    return path


def fsync_path(path: str | Path, folder: bool = False) -> None:
    """fsync a file (or, with ``folder``, a folder's entries); file systems that cannot sync a
    folder (EINVAL, ENOTSUP) are tolerated."""
    import errno
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if folder else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    except OSError as exc:
        if not folder or exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def durable_replace(tmp: str | Path, path: str | Path) -> None:
    """Rename the finished temporary file ``tmp`` over ``path`` durably: fsync the file before the
    rename (its data is on disk before its name is) and its folder after it (the new name is)."""
    fsync_path(tmp)
    os.replace(tmp, path)
    fsync_path(Path(path).parent, folder=True)


def temp_name(path: Path) -> Path:
    """The temporary name a file is written under before its rename (``.<name>.tmp-<pid>``; stale
    ones of dead processes are removed by :func:`remove_stale_temps`)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def is_temp_name(path: Path) -> bool:
    """True for a name :func:`temp_name` (or a writer keeping the suffix after it, such as
    ``.<name>.tmp-<pid>.png``) gives: a file under way, not a result."""
    return path.name.startswith(".") and ".tmp-" in path.name


def remove_stale_temps(folder: Path) -> None:
    """Temporary files of a killed run in ``folder`` (``.<name>.tmp-<pid>`` whose process is gone);
    those of live processes are kept."""
    for tmp in folder.glob(".*.tmp-*") if folder.is_dir() else []:
        try:
            pid = int(tmp.name.rsplit("-", 1)[1].split(".")[0])
            os.kill(pid, 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except (ValueError, PermissionError, OSError):
            pass


def atomic_write_bytes(path: str | Path, data: bytes, field: str = "--out") -> None:
    """``data`` to ``path`` under a temporary name, fsynced, renamed, folder fsynced (durable
    once returned, never half-written); an OSError becomes RailbenchInputError naming ``field``."""
    path = Path(path)
    tmp = temp_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        durable_replace(tmp, path)
    except OSError as exc:
        raise RailbenchInputError(field, str(path), "allowed: a file in a folder you can write to",
                                  f"writing failed: {exc.strerror or exc}") from None
    finally:
        _remove_quietly(tmp)


def _remove_quietly(path: Path) -> None:
    """Remove a temporary if it is there; a path that cannot even be looked at (its folder is a
    file, or unreadable) has nothing to remove, and the error already raised is the one to show."""
    try:
        path.unlink(missing_ok=True)
    except OSError:
        pass


@contextlib.contextmanager
def staged_files(field: str, where: Path):
    """Several files committed together: the block writes each to ``temp_name(final)`` and appends
    ``(tmp, final)`` to the yielded list; on success every temporary is fsynced, then all are
    renamed and their folders fsynced (no name changes before every file's data is on disk); on
    failure none is renamed and the temporaries are removed. OSError -> RailbenchInputError."""
    written: list[tuple[Path, Path]] = []
    try:
        yield written
        for tmp, _ in written:
            fsync_path(tmp)
        for tmp, final in written:
            os.replace(tmp, final)
        for folder in sorted({final.parent for _, final in written}):
            fsync_path(folder, folder=True)
    except OSError as exc:
        raise RailbenchInputError(field, str(where), "allowed: a folder you can write to",
                                  f"writing failed: {exc.strerror or exc}") from None
    finally:
        for tmp, _ in written:
            _remove_quietly(tmp)


@contextlib.contextmanager
def atomic_h5(path: Path, overwrite: bool):
    """Open a temporary HDF5 file beside ``path``; rename it into place only when the block
    finishes without error (and ``path`` did not appear meanwhile unless ``overwrite``). The file
    is fsynced before the rename and its folder after it (durable_replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as h:
            yield h
        if path.exists() and not overwrite:
            raise RailbenchInputError("--out", str(path), "file appeared while running; pass --overwrite to replace it")
        durable_replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
