"""Result files that survive a kill: atomic writes, checkpoint sets, and output folders replaced whole.

A file that is a result (a checkpoint, a route a robot may drive) is never rewritten in place: it is written to a
temporary file in the same folder, flushed to disk and moved over the old one with ``os.replace``, so that a reader
(or a run resumed after ``kill -9`` or a power loss) finds either the old file or the new one, never a part of it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import shutil
from pathlib import Path
from typing import Callable, Optional, Union

PathLike = Union[str, Path]

#: Folders ``--out`` must never be, nor lie inside: the system's own.
SYSTEM_FOLDERS = ("/bin", "/boot", "/dev", "/etc", "/lib", "/lib32", "/lib64", "/proc", "/run", "/sbin", "/sys",
                  "/usr", "/var")


def _fsync_folder(folder: Path) -> None:
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:  # some platforms cannot open folders; the rename is still atomic there
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def _fsync_file(path: Path) -> None:
    with open(path, "rb+") as handle:
        handle.flush()
        os.fsync(handle.fileno())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_partials(folder: Path, name: str) -> None:
    """Remove what killed writers left of ``name`` in ``folder``: ``.<name>.partial-<pid>`` and ``.<name>.old-<pid>``
    files or folders whose process is gone (a live writer's are kept)."""
    for leftover in folder.glob(f".{name}.*-*"):
        kind, _, pid = leftover.name[len(name) + 2:].rpartition("-")
        if kind not in ("partial", "old") or not pid.isdigit() or _alive(int(pid)):
            continue
        if leftover.is_dir() and not leftover.is_symlink():
            shutil.rmtree(leftover, ignore_errors=True)
        else:
            leftover.unlink(missing_ok=True)


def atomic_write(path: PathLike, write: Callable[[Path], None]) -> Path:
    """
    Write ``path`` through ``write(temporary_path)``, then move it into place at once.

    The temporary file lies in the same folder (a rename across file systems is not atomic) and is removed if
    ``write`` fails. ``os.replace`` replaces a symbolic link at ``path`` itself: the link's target is never written.

    :param path: the file to write
    :param write: writes the whole file at the path it is given
    :return: ``path``
    """
    path = Path(path)
    remove_stale_partials(path.parent, path.name)
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
    try:
        write(partial)
        if not partial.exists():  # some writers add a suffix (SB3's save adds .zip to a name without one)
            raise FileNotFoundError(f"the writer of {path} wrote nothing at {partial}")
        _fsync_file(partial)
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)
    return path


def atomic_write_text(path: PathLike, text: str) -> Path:
    """:func:`atomic_write` of a text (UTF-8)."""
    return atomic_write(path, lambda partial: partial.write_text(text, encoding="utf-8"))


# ---------------------------------------------------------------- checkpoint sets
#: The pointer file naming a checkpoint folder's current set.
LATEST = "LATEST"


def write_checkpoint_set(folder: PathLike, step: int, write: Callable[[Path], None]) -> Path:
    """
    Write a set of files that belong together (model, replay buffer, state) as one checkpoint.

    ``write(set_folder)`` fills a new folder ``folder/step-<step>``; only when it returns is the pointer
    ``folder/LATEST`` moved to it (atomically), and only then are the older sets removed. A kill at any moment
    leaves the pointer on the previous complete set.

    :return: the new set's folder
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = f"step-{int(step):012d}"
    new = folder / name
    previous = latest_checkpoint_set(folder)
    if new.exists() and new != previous:
        shutil.rmtree(new)  # an incomplete set of an earlier, killed write
    for leftover in folder.glob(".step-*"):
        remove_stale_partials(folder, leftover.name.split(".")[1])
    staging = folder / f".{name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        write(staging)
        for file in staging.iterdir():
            _fsync_file(file)
        _fsync_folder(staging)
        if new == previous:  # the same step again (a save at the stop right after a periodic one)
            old = folder / f".{name}.old-{os.getpid()}"
            os.rename(new, old)
            os.rename(staging, new)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(staging, new)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    atomic_write_text(folder / LATEST, name + "\n")
    for other in folder.iterdir():
        if other.is_dir() and other.name.startswith("step-") and other.name != name:
            shutil.rmtree(other, ignore_errors=True)
        elif other.name.startswith(".step-") and ".partial-" in other.name:
            shutil.rmtree(other, ignore_errors=True)
    return new


def latest_checkpoint_set(folder: PathLike) -> Optional[Path]:
    """The folder of the current checkpoint set in ``folder`` (see :func:`write_checkpoint_set`), or None."""
    pointer = Path(folder) / LATEST
    try:
        name = pointer.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None
    if not name.startswith("step-") or "/" in name or not (Path(folder) / name).is_dir():
        return None
    return Path(folder) / name


# ---------------------------------------------------------------- output folders replaced whole
#: The file that marks a folder as written by one of the package's commands (so ``--overwrite`` may replace it).
MARKER = ".sb3-ecpp"


def check_output_folder(out: PathLike, flag: str = "--out") -> Path:
    """
    Refuse an output folder that must not be written: a system folder or one inside it, a symbolic link, a file.

    :raises ValueError: naming ``flag`` and why
    """
    out = Path(out)
    if out.is_symlink():
        raise ValueError(f"{flag} {out} is a symbolic link; give the folder itself")
    resolved = out.resolve()
    for system in SYSTEM_FOLDERS:
        if resolved == Path(system) or Path(system) in resolved.parents:
            raise ValueError(f"{flag} {out} is a system folder ({system}); choose a folder of your own")
    if resolved == Path(resolved.anchor) or resolved == Path.home().resolve():
        raise ValueError(f"{flag} {out} is {'the root folder' if resolved == Path(resolved.anchor) else 'your home'}"
                         f"; choose a folder for the results")
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out} is a file, not a folder")
    return out


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False where that is not available."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    result = renameat2(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange)
    return result == 0


def replace_folder(out: PathLike, write: Callable[[Path], None], flag: str = "--out") -> Path:
    """
    Write a set of result files as a whole: ``write(staging)`` fills a new folder beside ``out``, which then takes
    the place of ``out`` in one step (the old folder, with every file of the previous run, is removed after).

    A reader of ``out`` sees the old complete set or the new one. ``out`` may exist only if it is empty or was
    written by this function (it holds the marker file), so that a folder of the user's is never replaced.

    :raises ValueError: naming ``flag``, for a folder that is not ours or not writable
    """
    out = check_output_folder(out, flag)
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise ValueError(f"{flag} {out} holds files that sb3-ecpp did not write; choose an empty or new folder")
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    remove_stale_partials(parent, out.name)
    staging = parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        write(staging)
        (staging / MARKER).write_text("written by sb3-ecpp; --overwrite replaces this folder whole\n")
        for file in staging.rglob("*"):
            if file.is_file():
                _fsync_file(file)
        _fsync_folder(staging)
        if not out.exists():
            os.rename(staging, out)
        elif _exchange(staging, out):
            shutil.rmtree(staging)  # now the old folder
        else:  # no atomic exchange here: the old folder moves aside first, then the new one in
            old = parent / f".{out.name}.old-{os.getpid()}"
            os.rename(out, old)
            os.rename(staging, out)
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _fsync_folder(parent)
    return out
