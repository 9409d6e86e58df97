"""What a bag writer may touch: the output lock and the files of a bag gear_twin wrote.

**Output lock.** A writer holds ``<bag>/.gear_twin.lock`` for its whole run
(:class:`OutputLock`): the file is created with the holder's pid, host, command and start
time, and an exclusive ``flock`` is kept on it until the writer closes. The kernel drops the
``flock`` when the holder dies, so a second writer is refused while the holder lives
(one line naming pid, host and command) and a lock left by a dead writer is *stale*: it is
reported and taken over.

**Replacing a bag** (``--force`` / ``--overwrite``). Only what is recognisably a bag
gear_twin wrote is deleted (:func:`replaceable_files`): its ``metadata.yaml``, the files
it lists, the ``.mcap`` files whose MCAP header names the gear_twin writer, a
``metadata.yaml.tmp`` (or its exclusive temporary ``.metadata.yaml.*.tmp``) and the lock.
A folder holding anything else (a user's notes, a sub-folder, another tool's bag) is
refused as a whole; so are ``/``, the home folder,
the working directory and any folder that contains it (:func:`refuse_dangerous`).
Nothing is ever removed recursively.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import sys
import time
from pathlib import Path
from typing import Any
from collections.abc import Callable

import yaml

from gear_twin.errors import DataError
from gear_twin.runtime.securefile import atomic_write

#: the lock file held in a bag folder while it is written
LOCK_NAME = '.gear_twin.lock'
#: MCAP header library string of every bag gear_twin writes (prefix)
LIBRARY = 'gear_twin bagio'
#: the MCAP file magic (start and end of a complete file)
MCAP_MAGIC = b'\x89MCAP0\r\n'


def _holder_text(info: dict) -> str:
    return (f"pid {info.get('pid', '?')} on host {info.get('host', '?')} "
            f"({info.get('command', '?')}, since {info.get('started', '?')})")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputLock:
    """The lock file of a bag folder, held (``flock``) from :meth:`acquire` to
    :meth:`release`. ``stale`` is the holder text of a dead writer's lock that was taken
    over ('' if none)."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._fd: int | None = None
        self.stale = ''
        self.created = False

    def acquire(self) -> OutputLock:
        """Take the lock; :class:`DataError` naming the holder if a live writer has it."""
        self.created = not self.path.exists()
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise DataError(f"cannot create the lock file {str(self.path)!r}: "
                            f"{exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            info = _read_info(fd)
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                raise DataError(f"bag {str(self.path.parent)!r} is being written by "
                                f"{_holder_text(info)}; not touching it (stop that "
                                f"writer or choose another output)") from None
            raise DataError(f"cannot lock {str(self.path)!r}: {exc.strerror}") from None
        old = _read_info(fd)
        if old:
            pid = old.get('pid')
            dead = isinstance(pid, int) and old.get('host') == socket.gethostname() \
                and not _pid_alive(pid)
            self.stale = _holder_text(old) + (' (not running)' if dead else
                                              ' (its lock was released)')
        info = {'pid': os.getpid(), 'host': socket.gethostname(),
                'command': ' '.join(os.path.basename(a) if i == 0 else a
                                    for i, a in enumerate(sys.argv))[:300],
                'started': time.strftime('%Y-%m-%dT%H:%M:%S%z')}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + '\n').encode(), 0)
        self._fd = fd
        return self

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self, remove: bool = True) -> None:
        """Drop the lock (and remove the file). Safe to call twice."""
        if self._fd is None:
            return
        if remove:
            try:
                self.path.unlink()
            except OSError:
                pass
        os.close(self._fd)
        self._fd = None


def _read_info(fd: int) -> dict:
    try:
        text = os.pread(fd, 4096, 0).decode('utf-8', 'replace').strip()
        info = json.loads(text) if text else {}
        return info if isinstance(info, dict) else {}
    except (OSError, ValueError):
        return {'pid': '?', 'host': '?', 'command': 'unreadable lock file'}


def lock_holder(folder: str | Path) -> str:
    """The holder text of a *live* lock of ``folder`` ('' if nobody writes it)."""
    path = Path(folder) / LOCK_NAME
    if not path.is_file():
        return ''
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return ''
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return _holder_text(_read_info(fd))
        return ''
    finally:
        os.close(fd)


# --------------------------------------------------------------------------- replacing
def refuse_dangerous(path: Path) -> None:
    """:class:`DataError` if ``path`` is ``/``, the home folder, the working directory or
    one of its parents: never a bag output to replace."""
    try:
        real = path.resolve()
    except OSError:
        return
    cwd = Path.cwd().resolve()
    home = Path.home().resolve()
    if real == Path(real.anchor) or real == home or real == cwd or real in cwd.parents:
        what = ('the file-system root' if real == Path(real.anchor) else
                'the home folder' if real == home else
                'the working directory' if real == cwd else
                'a parent of the working directory')
        raise DataError(f"output {str(path)!r} is {what}; refusing to replace it "
                        f"(give a bag folder of its own)")


def mcap_library(path: Path) -> str:
    """The library string of an MCAP file's header record ('' if none / not MCAP)."""
    try:
        if not path.is_file():
            return ''
        with open(path, 'rb') as fh:
            head = fh.read(4096)
    except OSError:
        return ''
    if not head.startswith(MCAP_MAGIC) or len(head) < 17 or head[8] != 0x01:
        return ''
    pos = 17
    try:
        n = int.from_bytes(head[pos:pos + 4], 'little')
        pos += 4 + n
        n = int.from_bytes(head[pos:pos + 4], 'little')
        return head[pos + 4:pos + 4 + n].decode('utf-8', 'replace')
    except (IndexError, ValueError):
        return ''


def _listed_files(meta: Path) -> tuple[list[str], bool]:
    """(files listed by a rosbag2 metadata.yaml, has gear_twin custom data)."""
    try:
        if not meta.is_file() or meta.stat().st_size > (1 << 24):
            return [], False
        info = (yaml.safe_load(meta.read_text(encoding='utf-8')) or {}).get(
            'rosbag2_bagfile_information') or {}
    except (OSError, ValueError, yaml.YAMLError, AttributeError):
        return [], False
    if not isinstance(info, dict):
        return [], False
    files = [str(p) for p in (info.get('relative_file_paths') or []) if isinstance(p, str)]
    custom = info.get('custom_data') or {}
    ours = isinstance(custom, dict) and any(str(k).startswith('gear_twin.') for k in custom)
    return files, ours


def replaceable_files(folder: Path) -> list[Path]:
    """The files of the gear_twin bag in ``folder`` that replacing it deletes.

    Raises :class:`DataError` (one line) when the folder holds anything that is not part of
    a bag gear_twin wrote: other files, sub-folders, another writer's bag."""
    entries = sorted(folder.iterdir())
    meta = folder / 'metadata.yaml'
    listed, ours = _listed_files(meta)
    ours_mcap = {e.name for e in entries if e.name.endswith('.mcap') and not e.is_symlink()
                 and mcap_library(e).startswith(LIBRARY)}
    ours = ours or bool(ours_mcap)
    own: list[Path] = []
    foreign: list[str] = []
    for e in entries:
        name = e.name
        if e.is_symlink() or not e.is_file():
            foreign.append(name + ('/' if e.is_dir() and not e.is_symlink() else ''))
        elif name == LOCK_NAME or name == 'metadata.yaml.tmp' or (
                name.startswith('.metadata.yaml.') and name.endswith('.tmp')) or name in ours_mcap or (name == 'metadata.yaml' and (listed or ours)):
            own.append(e)
        elif name in listed and not name.endswith('.mcap'):
            foreign.append(name)         # a listed file we never write (e.g. sqlite3)
        else:
            foreign.append(name)
    if meta.is_file() and not ours:
        raise DataError(f"output {str(folder)!r} is a bag not written by gear_twin; not "
                        f"deleting it (choose another output)")
    if foreign:
        shown = ', '.join(foreign[:4]) + (f' and {len(foreign) - 4} more'
                                          if len(foreign) > 4 else '')
        raise DataError(f"output {str(folder)!r} is not a bag gear_twin wrote: it holds "
                        f"other files ({shown}); not deleting anything (choose another "
                        f"output or move them)")
    return own


def preflight(path: str | Path, overwrite: bool) -> None:
    """Refuse early (before a long computation) what :class:`BagWriter` would refuse:
    an existing output without ``overwrite``, a file, a dangerous folder, a folder holding
    files of its own, a bag another writer is writing."""
    path = Path(path)
    if not (path.exists() or path.is_symlink()):
        return
    if path.is_symlink() or not path.is_dir():
        raise DataError(f'output bag {str(path)!r} exists and is not a folder; not '
                        f'overwriting it (choose another output)')
    holder = lock_holder(path)
    if holder:
        raise DataError(f'bag {str(path)!r} is being written by {holder}; not touching it '
                        f'(stop that writer or choose another output)')
    if not overwrite:
        raise DataError(f'output bag {str(path)!r} already exists (choose another output '
                        f'or pass --force)')
    refuse_dangerous(path)
    replaceable_files(path)


def check_regular_files(path: str | Path) -> None:
    """:class:`DataError` (one line) if the bag at ``path`` — a file, or a folder's
    ``metadata.yaml`` and storage files — is anything but regular files (a FIFO would
    block a reader forever, a device or socket is no bag)."""
    path = Path(path)
    if path.is_dir():
        cands = [e for e in path.iterdir()
                 if e.name == 'metadata.yaml' or e.suffix in ('.mcap', '.db3', '.zstd')]
    else:
        cands = [path]
    for f in cands:
        try:
            mode = os.stat(f).st_mode
        except OSError:
            continue                      # a dangling link: the reader says it is missing
        if not stat.S_ISREG(mode):
            kind = ('a FIFO (named pipe)' if stat.S_ISFIFO(mode) else
                    'a directory' if stat.S_ISDIR(mode) else
                    'a socket' if stat.S_ISSOCK(mode) else 'a device or special file')
            raise DataError(f'bag {str(path)!r}: {str(f)!r} is {kind}, not a regular file; '
                            f'refusing to read it')


# --------------------------------------------------------------------------- other outputs
def check_file_output(out: str | Path, overwrite: bool, *, inputs: Path | None = None) -> Path:
    """Refuse an output file that would clobber what it must not: an existing file without
    ``overwrite``; a folder, FIFO or device; anything inside the ``inputs`` bag folder
    (its own files). Returns ``out`` as a Path."""
    out = Path(out)
    if inputs is not None:
        bag = Path(inputs).resolve()
        target = out.resolve()
        if bag.is_dir() and (target == bag or bag in target.parents):
            raise DataError(f"output {str(out)!r} is inside the input bag {str(inputs)!r}; "
                            f"write it elsewhere (the bag's own files are never replaced)")
        if target == bag:
            raise DataError(f"output {str(out)!r} is the input bag itself")
    if out.exists() or out.is_symlink():
        if out.is_dir():
            raise DataError(f"output {str(out)!r} is a folder; give a file name")
        if not out.is_file():
            raise DataError(f"output {str(out)!r} exists and is not a regular file")
        if not overwrite:
            raise DataError(f"output CSV {str(out)!r} already exists (pass --force)")
    return out


def write_atomically(out: Path, write: Callable[[Any], None], *, mode: str = 'w') -> None:
    """Call ``write(fh)`` on a temporary file next to ``out`` and rename it to ``out`` when
    it succeeded: a reader never sees a partial file and a failed write (disk full)
    leaves ``out`` as it was, the temporary file removed; one-line :class:`DataError`."""
    try:      # an exclusive temporary (a link planted at its name is never followed)
        atomic_write(Path(out), writer=write, mode=mode)
    except OSError as exc:
        raise DataError(f"cannot write {str(out)!r}: {exc.strerror or exc}; nothing was "
                        f"written (the previous file, if any, is unchanged)") from None
