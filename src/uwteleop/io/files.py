"""Files a command writes: atomic writes, the output-folder policy, the manifest and the lock.

Every file of a result is written to a temporary file in its folder, flushed to disk (``fsync``) and
renamed into place, so a reader never sees half a file and an interrupted command leaves the previous
file whole.  Every command that writes a folder (``run``, ``reproduce``, ``analyze``, ``compare``,
``sweep``, ``montecarlo``, ``serve --out``) prepares it with :func:`prepare_out_dir` (``report``, which
writes into an existing folder, holds it with :func:`hold_folder`), which

- refuses a folder that already holds files unless the user says to write over it (``--force``) or,
  for a study, to continue it (``--resume``);
- takes an exclusive lock (``fcntl.flock`` on ``.uwteleop.lock`` in the folder) held until the command
  ends (:func:`output_scope`), so a second command on the same folder fails at once;
- keeps a manifest, ``.uwteleop-manifest.json``: every file this tool wrote into the folder, with its
  SHA-256 and size, updated after each write.  ``--force`` deletes only files listed there whose content
  is unchanged; any other file (a user's ``--config`` file, their own notes or ``chunks/``) is left
  alone, and a write that would replace one is refused (:class:`~uwteleop.errors.ConfigError`).

A command that fails before writing anything leaves no folder it created behind.

No path leaves the folder.  Every write, read, hash and delete inside a held folder walks from the
folder's own descriptor one name at a time with ``O_NOFOLLOW`` (``openat``), so a symbolic link inside
the folder -- a manifest entry ``link/notes.txt`` with ``link`` pointing elsewhere, a symlinked
sub-folder or ``chunks/``, a symlinked file -- is never followed: a write through one is refused with
one line naming it, a ``--force`` delete skips it (with a warning), and a file reached through one is
not "the tool's".  The folder itself may be a link (the user named it); nothing under it is followed.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import fcntl
import hashlib
import json
import os
import secrets
import stat
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..errors import ConfigError

__all__ = ["atomic_write_bytes", "atomic_write_text", "prepare_out_dir", "precheck_out_dir",
           "hold_folder", "read_in_folder", "output_scope", "MANIFEST",
           "LOCK", "read_manifest", "claim", "open_stream", "file_sha256", "LinkInFolder", "check_data_file"]

def check_data_file(path) -> os.stat_result:
    """The stat of a data file about to be loaded, or :class:`~uwteleop.errors.DataFileError` naming the
    file and why it cannot be one: missing or unreadable, not a regular file, empty."""
    from ..errors import DataFileError

    try:
        st = os.stat(path)
    except OSError as exc:
        raise DataFileError(path, exc.strerror or str(exc)) from None
    if not stat.S_ISREG(st.st_mode):
        raise DataFileError(path, "not a regular file")
    if st.st_size == 0:
        raise DataFileError(path, "the file is empty")
    return st


MANIFEST = ".uwteleop-manifest.json"
LOCK = ".uwteleop.lock"
_TOOL_NAMES = frozenset({MANIFEST, LOCK})

_UMASK = os.umask(0)
os.umask(_UMASK)


_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC


class LinkInFolder(ConfigError):
    """A path inside an output folder passes through (or is) a symbolic link, which uwteleop does not
    follow.  ``rel`` is the path of the link, relative to the folder."""

    def __init__(self, label: str, root, rel: str):
        self.rel = rel
        super().__init__(f"{label} {str(root)!r}: {rel!r} is a symbolic link; uwteleop does not follow "
                         "links inside its folders (nothing is read, written or deleted through one): "
                         "remove the link or choose another folder")


def _walk(root_fd: int, parts, *, create: bool = False, label: str = "--out", root="") -> int:
    """A descriptor of the folder ``root/parts...``, opened one name at a time from ``root_fd`` with
    ``O_NOFOLLOW`` (``create``: making the missing ones).  Raises :class:`LinkInFolder` if a name is a
    symbolic link, OSError (ENOENT, ENOTDIR) otherwise; the caller closes the descriptor."""
    fd = os.dup(root_fd)
    done: list[str] = []
    try:
        for part in parts:
            done.append(part)
            if create:
                with contextlib.suppress(FileExistsError):
                    os.mkdir(part, 0o777, dir_fd=fd)
            try:
                nfd = os.open(part, _DIR_FLAGS, dir_fd=fd)
            except OSError as exc:
                if exc.errno in (errno.ENOTDIR, errno.ELOOP) and _is_link(fd, part):
                    raise LinkInFolder(label, root, "/".join(done)) from None
                raise
            os.close(fd)
            fd = nfd
        return fd
    except BaseException:
        os.close(fd)
        raise


def _is_link(dir_fd: int, name: str) -> bool:
    try:
        return stat.S_ISLNK(os.stat(name, dir_fd=dir_fd, follow_symlinks=False).st_mode)
    except OSError:
        return False


def _parts(rel: str) -> tuple[str, ...]:
    return tuple(p for p in Path(rel).parts if p not in ("", "."))


def file_sha256(path: str | Path, dir_fd: int | None = None) -> str | None:
    """SHA-256 (hex) of a regular file's content; None if it is not a readable regular file (a
    symbolic link is not one: it is not followed).  ``dir_fd``: ``path`` is relative to that folder."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        h = hashlib.sha256()
        while chunk := os.read(fd, 1 << 20):
            h.update(chunk)
        return h.hexdigest()
    except OSError:
        return None
    finally:
        os.close(fd)


@dataclass
class _Folder:
    """An output folder this process holds: its lock, what it wrote (manifest) and what it created."""

    root: Path
    label: str
    lock_fd: int
    root_fd: int = -1                              # the folder, opened once; every path walks from it
    files: dict = field(default_factory=dict)      # relative path -> {"sha256", "bytes"}
    dirs: set = field(default_factory=set)         # relative folders this tool made inside
    created: list = field(default_factory=list)    # folders (absolute) this command created
    claimed: set = field(default_factory=set)      # relative paths a caller may replace though foreign
    wrote: bool = False

    def rel(self, path: Path) -> str:
        return os.path.relpath(_abs(path), self.root)

    def ours(self, rel: str) -> bool:
        """The file at ``rel`` is one this tool wrote and nobody changed since (reached without a
        symbolic link: one through a link is not the tool's)."""
        entry = self.files.get(rel)
        return entry is not None and self.sha256(rel) == entry["sha256"]

    def dir_fd(self, rel_dir: str, create: bool = False) -> int:
        """A descriptor of the folder ``rel_dir`` inside (no link followed; the caller closes it)."""
        return _walk(self.root_fd, _parts(rel_dir), create=create, label=self.label, root=self.root)

    def sha256(self, rel: str) -> str | None:
        """:func:`file_sha256` of the file ``rel`` inside, reached without following a link."""
        parts = _parts(rel)
        if not parts:
            return None
        try:
            dfd = _walk(self.root_fd, parts[:-1], label=self.label, root=self.root)
        except (OSError, ConfigError):
            return None
        try:
            return file_sha256(parts[-1], dir_fd=dfd)
        finally:
            os.close(dfd)

    def lstat(self, rel: str):
        """``os.lstat`` of ``rel`` inside, or None if it is absent; :class:`LinkInFolder` if a folder
        on its way is a link."""
        parts = _parts(rel)
        if not parts:
            return os.fstat(self.root_fd)
        try:
            dfd = _walk(self.root_fd, parts[:-1], label=self.label, root=self.root)
        except FileNotFoundError:
            return None
        try:
            return os.stat(parts[-1], dir_fd=dfd, follow_symlinks=False)
        except FileNotFoundError:
            return None
        finally:
            os.close(dfd)

    def write(self, rel: str, data: bytes) -> None:
        """Write ``data`` to ``rel`` inside: a temporary file in its folder, fsync, atomic rename, all
        relative to the folder's descriptor (no link followed; a link at ``rel`` itself is replaced by
        the file, never written through)."""
        parts = _parts(rel)
        try:
            dfd = _walk(self.root_fd, parts[:-1], label=self.label, root=self.root)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(self.root / rel)) from None
        try:
            _write_at(dfd, parts[-1], data, str(self.root / rel))
        finally:
            os.close(dfd)

    def unlink(self, rel: str) -> None:
        parts = _parts(rel)
        dfd = _walk(self.root_fd, parts[:-1], label=self.label, root=self.root)
        try:
            os.unlink(parts[-1], dir_fd=dfd)
        finally:
            os.close(dfd)

    def rmdir(self, rel: str) -> None:
        """Remove the empty folder ``rel`` inside (OSError if it is not empty, absent or a link)."""
        parts = _parts(rel)
        if not parts:
            return
        dfd = _walk(self.root_fd, parts[:-1], label=self.label, root=self.root)
        try:
            if _is_link(dfd, parts[-1]):
                raise OSError(errno.ENOTDIR, "a symbolic link", rel)
            os.rmdir(parts[-1], dir_fd=dfd)
        finally:
            os.close(dfd)

    def listdir(self, rel_dir: str = "") -> list[str]:
        dfd = self.dir_fd(rel_dir)
        try:
            return os.listdir(dfd)
        finally:
            os.close(dfd)

    def save_manifest(self) -> None:
        doc = dict(tool="uwteleop", version=__version__,
                   note="files uwteleop wrote into this folder; --force deletes only these, when unchanged",
                   files=dict(sorted(self.files.items())), dirs=sorted(self.dirs))
        _write_at(self.root_fd, MANIFEST, (json.dumps(doc, indent=1) + "\n").encode(),
                  str(self.root / MANIFEST))


_HELD: dict[Path, _Folder] = {}       # folders this process holds, by absolute path
_SCOPES: list[list[_Folder]] = []     # folders opened inside each active output_scope


def _abs(path) -> Path:
    return Path(os.path.abspath(path))


def _folder_of(path: Path) -> _Folder | None:
    """The held folder that contains ``path`` (the innermost), or None."""
    p = _abs(path)
    best = None
    for root, f in _HELD.items():
        if (p == root or root in p.parents) and (best is None or len(root.parts) > len(best.root.parts)):
            best = f
    return best


_MAX_MANIFEST = 64 << 20


def read_manifest(folder: str | Path, dir_fd: int | None = None) -> dict:
    """The manifest of ``folder``: ``{"files": {relative path: {"sha256", "bytes"}}, "dirs": [...]}``
    (empty if there is none, it is a link or it cannot be read: then nothing in the folder counts as
    the tool's).  ``dir_fd``: the folder's descriptor (the manifest is opened relative to it)."""
    try:
        fd = os.open(MANIFEST if dir_fd is not None else Path(folder) / MANIFEST,
                     os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd)
    except OSError:
        return {"files": {}, "dirs": set()}
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode) or os.fstat(fd).st_size > _MAX_MANIFEST:
            return {"files": {}, "dirs": set()}
        with os.fdopen(os.dup(fd), "rb") as fh:
            doc = json.loads(fh.read(_MAX_MANIFEST).decode("utf-8"))
        files = {str(k): dict(sha256=str(v["sha256"]), bytes=int(v["bytes"]))
                 for k, v in doc.get("files", {}).items()}
        dirs = {str(d) for d in doc.get("dirs", [])}
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return {"files": {}, "dirs": set()}
    finally:
        os.close(fd)

    def inside(k):   # only paths inside the folder: a hand-edited manifest cannot point elsewhere
        return not os.path.isabs(k) and ".." not in Path(k).parts and bool(_parts(k))

    return {"files": {os.path.normpath(k): v for k, v in files.items() if inside(k)},
            "dirs": {os.path.normpath(d) for d in dirs if inside(d)}}


def _write_file(path: Path, data: bytes) -> None:
    """Temporary file in the same folder, fsync, atomic rename (no manifest bookkeeping); SIGINT and
    SIGTERM wait until it is done (:func:`_signals_deferred`)."""
    with _signals_deferred():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_UMASK)      # mkstemp makes 0600; give the file the usual mode
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


def _signals_deferred():
    """SIGINT and SIGTERM wait until the file (and its manifest entry) is whole (:mod:`uwteleop._signals`:
    a signal between making the temporary file and the ``try`` that removes it left a ``.tmp``,
    seen once in the hostile suite's SIGTERM-during-a-study case)."""
    from .._signals import deferred

    return deferred()


def _write_at(dir_fd: int, name: str, data: bytes, shown: str) -> None:
    """:func:`_write_file` relative to the folder ``dir_fd``: a new temporary file (``O_EXCL``,
    ``O_NOFOLLOW``), fsync, ``rename`` over ``name`` (a link named ``name`` is replaced, not followed),
    with SIGINT/SIGTERM deferred until it is done (:func:`_signals_deferred`).  OSError carries
    ``shown`` as its file name."""
    with _signals_deferred():
        _write_at_now(dir_fd, name, data, shown)


def _write_at_now(dir_fd: int, name: str, data: bytes, shown: str) -> None:
    for _ in range(100):
        tmp = f".{name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666,
                         dir_fd=dir_fd)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, shown) from None
    else:
        raise OSError(errno.EEXIST, "cannot make a temporary file", shown)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
        os.close(fd)
        fd = -1
        os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException as exc:
        if fd >= 0:
            os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, exc.strerror, shown) from None
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder, fsync and an atomic rename.

    Inside an output folder prepared by :func:`prepare_out_dir` the file is recorded in the folder's
    manifest; replacing a file there that this tool did not write (or that was changed since) is refused.

    Raises
    ------
    ConfigError
        ``path`` is a file of the user's in an output folder.
    OSError
        The file cannot be written (disk full, permissions); no partial file is left.
    """
    path = Path(path)
    folder = _folder_of(path)
    if folder is not None:
        rel = folder.rel(path)
        if folder.lstat(rel) is not None and not folder.ours(rel) and rel not in folder.claimed:
            raise ConfigError(f"{folder.label} {str(folder.root)!r}: {rel!r} is not a file uwteleop wrote "
                              "(or it was changed since), so it is left alone; move it away or choose "
                              "another folder")
    if folder is None:
        _write_file(path, data)
        return path
    # the manifest first: if it cannot be written (disk full) nothing is; if the file then cannot be,
    # the entry goes back.  A file is never on disk without its entry (an entry whose file is absent,
    # or holds other content, protects that file: --force leaves it alone).
    # SIGINT/SIGTERM wait until the file and its entry agree (a signal between the write and the
    # bookkeeping would leave a whole file the manifest does not list)
    with _signals_deferred():
        before = folder.files.get(rel)
        folder.files[rel] = dict(sha256=hashlib.sha256(data).hexdigest(), bytes=len(data))
        try:
            folder.save_manifest()
            folder.write(rel, data)
        except BaseException:
            if before is None:
                folder.files.pop(rel, None)
            else:
                folder.files[rel] = before
            with contextlib.suppress(OSError):
                folder.save_manifest()
            raise
        folder.claimed.discard(rel)
        folder.wrote = True
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def open_stream(path: str | Path):
    """A new file at ``path`` to append to while a command runs (``uwteleop serve``'s trajectory, written
    each second so that a crash or ``kill -9`` leaves what was logged): a binary file object opened
    ``O_EXCL``, ``O_NOFOLLOW`` relative to the held folder (no link followed).  It is not in the
    manifest while it grows: the command replaces it with :func:`claim` + :func:`atomic_write_bytes`
    when it ends, and after a crash it is nobody's file, so ``--force`` leaves it alone.  A file of the
    tool's, unchanged, at ``path`` is replaced; anyone else's is refused (ConfigError, as a write is).

    Raises
    ------
    ConfigError
        ``path`` is a file uwteleop did not write (or it was changed since).
    OSError
        The file cannot be created.
    """
    path = Path(path)
    folder = _folder_of(path)
    if folder is None:
        return open(path, "xb")
    rel = folder.rel(path)
    if folder.lstat(rel) is not None:
        if not folder.ours(rel):
            raise ConfigError(f"{folder.label} {str(folder.root)!r}: {rel!r} is not a file uwteleop wrote "
                              "(or it was changed since; a run that did not finish leaves its log "
                              "there), so it is left alone; move it away or choose another folder")
        folder.unlink(rel)
        folder.files.pop(rel, None)
        folder.save_manifest()
    parts = _parts(rel)
    dfd = _walk(folder.root_fd, parts[:-1], label=folder.label, root=folder.root)
    try:
        fd = os.open(parts[-1], os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666,
                     dir_fd=dfd)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    finally:
        os.close(dfd)
    folder.claimed.add(rel)
    return os.fdopen(fd, "wb")


def claim(path: str | Path) -> None:
    """Let the next write replace the file at ``path`` in a held folder although the manifest does not
    list it unchanged (a study's chunk found corrupt on ``--resume``, reported and recomputed)."""
    folder = _folder_of(Path(path))
    if folder is not None:
        folder.claimed.add(folder.rel(Path(path)))


def make_dir(path: str | Path, label: str = "--out") -> Path:
    """A folder inside a held output folder (e.g. a study's ``chunks/``), recorded in its manifest."""
    path = Path(path)
    folder = _folder_of(path)
    if folder is None:
        if path.exists() and not path.is_dir():
            raise ConfigError(f"{label} {str(path)!r}: exists and is not a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"{label} {str(path)!r}: cannot create it: {exc.strerror or exc}") from None
        return path
    rel = folder.rel(path)
    if rel == ".":
        return path
    try:
        os.close(folder.dir_fd(rel, create=True))     # refuses a link on the way, never follows one
    except NotADirectoryError:
        raise ConfigError(f"{label} {str(path)!r}: exists and is not a folder") from None
    except OSError as exc:
        raise ConfigError(f"{label} {str(path)!r}: cannot create it: {exc.strerror or exc}") from None
    folder.dirs.add(rel)
    folder.save_manifest()
    return path


# --------------------------------------------------------------------------------------------------
# The lock
# --------------------------------------------------------------------------------------------------
def _lock(root: Path, label: str, root_fd: int) -> int:
    """An exclusive, non-blocking flock on ``root/.uwteleop.lock`` (opened relative to the folder's
    descriptor ``root_fd``); its fd.  The lock file is removed when released, so after locking we check
    that the path still names the file we locked."""
    for _ in range(20):
        try:
            fd = os.open(LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666 & ~_UMASK,
                         dir_fd=root_fd)
        except OSError as exc:
            raise ConfigError(f"{label} {str(root)!r}: cannot write in it: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = ""
            with contextlib.suppress(OSError, ValueError, IndexError):
                holder = f" (pid {int(os.pread(fd, 32, 0).decode().split()[0])})"
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ConfigError(f"{label} {str(root)!r}: another uwteleop command{holder} is writing "
                                  "to it; wait until it ends or choose another folder") from None
            raise ConfigError(f"{label} {str(root)!r}: cannot lock it: {exc.strerror or exc}") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(LOCK, dir_fd=root_fd, follow_symlinks=False).st_ino
        except OSError:
            same = False
        if same:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)          # the holder removed it as we opened it: take the new one
    raise ConfigError(f"{label} {str(root)!r}: cannot lock it (the lock file keeps changing)")


def _release(f: _Folder, failed: bool) -> None:
    """Unlock ``f``; a folder this command created and wrote nothing into is removed (if empty)."""
    _HELD.pop(f.root, None)
    drop = not f.wrote and not f.files
    if drop:
        with contextlib.suppress(OSError):
            os.unlink(MANIFEST, dir_fd=f.root_fd)
    with contextlib.suppress(OSError):
        os.unlink(LOCK, dir_fd=f.root_fd)
    with contextlib.suppress(OSError):
        os.close(f.lock_fd)
    if drop:
        for d in sorted(f.created, key=lambda p: len(p.parts), reverse=True):
            with contextlib.suppress(OSError):   # only if empty: a file the user put there meanwhile stays
                if f.root in d.parents:
                    f.rmdir(os.path.relpath(d, f.root))     # inside: no link followed
                else:
                    d.rmdir()        # the folder itself and the parents this command made for it
    with contextlib.suppress(OSError):
        os.close(f.root_fd)


@atexit.register
def _release_all() -> None:
    for f in list(_HELD.values()):
        _release(f, failed=False)


@contextlib.contextmanager
def output_scope():
    """Hold the output folders prepared inside this block until it ends: then unlock them, and remove
    those this command created but wrote nothing into.  Nested scopes join the outermost one (a
    study run from the command line keeps its folder locked until the command has written its tables)."""
    outer = not _SCOPES
    if outer:
        _SCOPES.append([])
    failed = False
    try:
        yield
    except BaseException:
        failed = True
        raise
    finally:
        if outer:
            for f in _SCOPES.pop():
                if f.root in _HELD:
                    _release(f, failed)


# --------------------------------------------------------------------------------------------------
# The output-folder policy
# --------------------------------------------------------------------------------------------------
def _missing_parents(path: Path) -> list[Path]:
    out, p = [], _abs(path)
    while not p.exists():
        out.append(p)
        if p.parent == p:
            break
        p = p.parent
    return out


def prepare_out_dir(path: str | Path, force: bool = False, *, resume: bool = False,
                    resumable: bool = False, label: str = "--out", expected=()) -> Path:
    """Create (or accept) the output folder ``path``, lock it and return it.

    A folder that already holds files is refused, so that nothing a user has written is silently
    overwritten, unless ``force`` (delete the files this tool wrote there before, as the manifest lists
    them, if unchanged; leave every other file alone) or ``resume`` (keep what is in it: a study that
    continues from its chunks; the caller checks that they belong to the same study).

    Parameters
    ----------
    path : str or Path
        The folder.  A folder inside one this process already holds (``reproduce``'s per-scenario
        folders) shares its lock and manifest.
    force, resume : bool
        Accept a folder that holds files.
    resumable : bool
        Whether the caller can resume (the error message then offers ``--resume``).
    label : str
        How the user named the folder, for the messages (``--out``, ``output folder``).
    expected : iterable of str
        Names (relative to ``path``) the command will write: one that exists and is not the tool's
        (unchanged) is refused now, before anything is deleted or written.

    Raises
    ------
    ConfigError
        ``path`` is a file, holds files (and neither flag is given), holds a user's file at a name
        in ``expected``, is locked by another command, or cannot be created.
    """
    path = Path(path)
    if os.path.lexists(path) and not path.is_dir():
        raise ConfigError(f"{label} {str(path)!r}: exists and is not a folder")
    parent = _folder_of(path)
    if parent is not None:
        return _prepare_inside(parent, path, force, resume, resumable, label, expected)
    missing = _missing_parents(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        for d in missing:
            with contextlib.suppress(OSError):
                d.rmdir()
        raise ConfigError(f"{label} {str(path)!r}: cannot create it: {exc.strerror or exc}") from None
    f = _hold(path, label, missing)
    try:
        _apply_policy(f, f.root, force, resume, resumable, label, expected, str(path))
        f.save_manifest()
    except BaseException:
        _release(f, failed=True)
        raise
    return path


def _hold(path: Path, label: str, missing=()) -> _Folder:
    """Open, lock and register the existing folder ``path`` (the parents in ``missing`` were made for
    it and go if nothing is written); joins the active :func:`output_scope`."""
    root = _abs(path)
    try:
        root_fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)   # the folder the user named
    except OSError as exc:
        for d in missing:
            with contextlib.suppress(OSError):
                d.rmdir()
        raise ConfigError(f"{label} {str(path)!r}: cannot open it: {exc.strerror or exc}") from None
    try:
        fd = _lock(root, label, root_fd)
    except ConfigError:
        os.close(root_fd)
        for d in missing:
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    m = read_manifest(root, dir_fd=root_fd)
    f = _Folder(root=root, label=label, lock_fd=fd, root_fd=root_fd, files=m["files"], dirs=m["dirs"],
                created=list(missing))
    _HELD[root] = f
    if _SCOPES:
        _SCOPES[-1].append(f)
    return f


def hold_folder(path: str | Path, label: str = "DIR") -> Path:
    """Lock the existing folder ``path`` for reading it and writing into it (``uwteleop report``): the
    same lock and manifest as :func:`prepare_out_dir`, without its emptiness rule (nothing is deleted).
    A folder inside one this process holds is held already."""
    path = Path(path)
    if not path.is_dir():
        raise ConfigError(f"{label} {str(path)!r}: no such folder")
    if _folder_of(path) is None:
        _hold(_owner(path), label)
    return path


def _owner(path: Path, depth: int = 3) -> Path:
    """The folder whose manifest lists the files of ``path`` (``reproduce/free`` is written through
    ``reproduce``'s manifest and lock): ``path`` itself, or one of its ``depth`` nearest parents."""
    p = _abs(path)
    for parent in list(p.parents)[:depth]:
        files = read_manifest(parent)["files"]
        rel = os.path.relpath(p, parent) + os.sep
        if any(k.startswith(rel) for k in files):
            return parent
    return p


def read_in_folder(path: str | Path, what: str, limit: int, *, truncate: bool = False) -> tuple[bytes, int]:
    """The bytes of the regular file ``path`` inside a held folder, read without following a link
    (:class:`LinkInFolder` otherwise) and at most ``limit`` of them: a larger file is refused
    (:class:`~uwteleop.errors.DataFileError`) or, with ``truncate``, its first ``limit`` bytes are
    returned.  Returns ``(data, size of the whole file)``.  A FIFO, a device or a folder is refused
    unread."""
    from ..errors import DataFileError

    path = Path(path)
    folder = _folder_of(path)
    if folder is None:
        raise ConfigError(f"{what} {str(path)!r}: not inside a folder this command holds")
    parts = _parts(folder.rel(path))
    try:
        dfd = folder.dir_fd(os.path.join(*parts[:-1]) if len(parts) > 1 else "")
    except OSError as exc:
        raise DataFileError(path, exc.strerror or str(exc)) from None
    try:
        try:
            fd = os.open(parts[-1], os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dfd)
        except OSError as exc:
            if _is_link(dfd, parts[-1]):
                raise LinkInFolder(folder.label, folder.root, folder.rel(path)) from None
            raise DataFileError(path, exc.strerror or str(exc)) from None
    finally:
        os.close(dfd)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise DataFileError(path, f"{what} is not a regular file")
        if st.st_size > limit and not truncate:
            raise DataFileError(path, f"{what} is {st.st_size / 2**20:.1f} MiB, more than the "
                                      f"{limit / 2**20:g} MiB this command reads")
        chunks, size = [], 0
        while size < limit:
            b = os.read(fd, min(1 << 20, limit - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
        return b"".join(chunks), max(st.st_size, size)
    except OSError as exc:
        raise DataFileError(path, exc.strerror or str(exc)) from None
    finally:
        os.close(fd)


def precheck_out_dir(root: str | Path, sub: str, force: bool, expected=(), label: str = "--out") -> None:
    """Check, changing nothing, that the folder ``root/sub`` could be prepared with ``force`` and
    ``expected`` inside the output folder ``root`` (by ``root``'s manifest): a command that writes
    several folders (``reproduce``) checks them all before it deletes or writes anything.  A link at
    ``sub`` (or at a name in it) is refused, not followed."""
    root, where = Path(root), Path(root) / sub
    try:
        root_fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return                       # no folder yet (or a file: prepare_out_dir says so)
    try:
        try:
            st = os.stat(sub, dir_fd=root_fd, follow_symlinks=False)
        except FileNotFoundError:
            return
        if stat.S_ISLNK(st.st_mode):
            raise LinkInFolder(label, root, sub)
        if not stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{label} {str(where)!r}: exists and is not a folder")
        sfd = _walk(root_fd, _parts(sub), label=label, root=root)
        try:
            if os.listdir(sfd) and not force:
                raise ConfigError(f"{label} {str(where)!r}: not empty, it already holds an earlier run; "
                                  f"choose another folder or pass {_opt('force', label)} to write over it")
            files = read_manifest(root, dir_fd=root_fd)["files"]
            for name in expected:
                rel = os.path.normpath(os.path.join(sub, name))
                try:
                    st = os.stat(name, dir_fd=sfd, follow_symlinks=False)
                except FileNotFoundError:
                    continue
                if rel not in files or file_sha256(name, dir_fd=sfd) != files[rel]["sha256"]:
                    raise ConfigError(
                        f"{label} {str(where)!r}: holds {name!r}, which uwteleop did not write (or which "
                        "was changed since); it is left alone: move it away or choose another folder")
        finally:
            os.close(sfd)
    finally:
        os.close(root_fd)


def _prepare_inside(f: _Folder, path: Path, force, resume, resumable, label, expected) -> Path:
    missing = _missing_parents(path)
    make_dir(path, label)
    f.created.extend(missing)
    _apply_policy(f, _abs(path), force, resume, resumable, label, expected, str(path))
    return path


def _apply_policy(f: _Folder, where: Path, force, resume, resumable, label, expected, shown) -> None:
    """Check the folder ``where`` (the held folder ``f`` or a folder inside it) against the policy,
    then, with ``force``, delete the files the manifest lists under it that are unchanged.  Nothing
    is followed through a link: an entry reached through one is not the tool's (it is skipped, with a
    warning), a link at a name the command will write is refused."""
    held = where == f.root
    here = "" if held else os.path.relpath(where, f.root)
    entries = [n for n in f.listdir(here) if not (held and n in _TOOL_NAMES)]
    if entries and not (force or resume):
        hint = f", or {_opt('resume', label)} to continue the study in it" if resumable else ""
        raise ConfigError(
            f"{label} {shown!r}: not empty, it already holds an earlier run; choose another folder "
            f"or pass {_opt('force', label)} to write over it{hint}"
        )
    prefix = "" if held else here + os.sep
    mine = {rel: e for rel, e in f.files.items() if rel.startswith(prefix)}
    unchanged = {rel for rel in mine if f.ours(rel)}
    for name in expected:
        rel = os.path.normpath(os.path.join(here, name))
        st = f.lstat(rel)                     # LinkInFolder: a folder on its way is a link
        if st is not None and stat.S_ISLNK(st.st_mode):
            raise LinkInFolder(label, f.root, rel)
        if st is not None and rel not in unchanged:
            raise ConfigError(
                f"{label} {shown!r}: holds {name!r}, which uwteleop did not write (or which was "
                "changed since); it is left alone: move it away or choose another folder")
    if force and not resume:
        for rel in sorted(mine):
            if rel in unchanged:
                with contextlib.suppress(FileNotFoundError):
                    f.unlink(rel)
            elif f.sha256(rel) is None and _through_link(f, rel):
                warnings.warn(f"{label} {str(f.root)!r}: {rel!r} is reached through a symbolic link; "
                              "it is not followed and left alone", stacklevel=3)
            f.files.pop(rel)        # deleted, or changed by the user: theirs now
        # the manifest's folders under ``where`` (not ``where`` itself: the command writes into it)
        for d in sorted((d for d in f.dirs if d.startswith(prefix) and d != here),
                        key=lambda d: len(Path(d).parts), reverse=True):
            with contextlib.suppress(OSError):
                f.rmdir(d)                             # only when empty, never through a link
            try:
                gone = f.lstat(d) is None
            except ConfigError:
                gone = True                            # under a link: not ours to keep track of
            if gone:
                f.dirs.discard(d)


def _through_link(f: _Folder, rel: str) -> bool:
    """Whether ``rel`` inside ``f`` is, or passes through, a symbolic link."""
    try:
        st = f.lstat(rel)
    except LinkInFolder:
        return True
    except OSError:
        return False
    return st is not None and stat.S_ISLNK(st.st_mode)


def _opt(name: str, label: str = "") -> str:
    """An option as the user names it: ``--force`` on the command line (under :func:`uwteleop.cli.main`,
    or a folder the caller names by its flag, ``--out``), ``force=True`` in Python."""
    from ..errors import cli_voice

    return f"--{name}" if cli_voice() or label.startswith("--") else f"{name}=True"
