"""Reading files the user names, and writing outputs, without harming anything the tool did not create.

Reading: :func:`read_capped` opens a path without blocking (a FIFO or a device never hangs the reader), checks on
the opened descriptor that it is a regular file no larger than a cap, and reads at most that many bytes. Every
failure is the caller's error class, with a message naming the field, the path and what is allowed.

Writing: an output folder of this tool carries a marker file, :data:`MARKER`, that lists every file the tool
wrote into it. :class:`OutputDir` writes a result into a new sibling folder and moves it into place when the block
succeeds. An existing folder is replaced only when it holds a previous result of this tool (the marker, and nothing
the marker does not list) and the caller said ``overwrite``; the swap is atomic (``renameat2(RENAME_EXCHANGE)``) and
then exactly the listed files of the old result are removed, never a whole tree. An empty folder is written into;
anything else (a non-empty folder of someone else, a file, a symlink) is refused before anything runs.
:class:`OutputFiles` applies the same rule file by file, for a shared folder such as docs/.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from f18_sil.core.errors import F18SilError
from f18_sim.core.files import read_capped, read_text_capped  # noqa: F401 - the readers live in the bottom layer

MARKER = ".f18-sil-output.json"
MARKER_MAX_BYTES = 1 << 20
MAX_PATH_CHARS = 4096
MAX_NAME_CHARS = 255


class OutputError(F18SilError, ValueError):
    """An output path that the tool refuses to write (it exists and is not ours, it cannot be created, ...)."""


def check_path_text(text: str, field: str) -> Path:
    """A path string the OS can take: not empty, no NUL, not too long (checked before any run starts)."""
    if not text:
        raise OutputError(f"{field} is empty; allowed: a folder path")
    if "\0" in text:
        raise OutputError(f"{field} contains a NUL character; allowed: a folder path")
    if len(text) > MAX_PATH_CHARS or any(len(part) > MAX_NAME_CHARS for part in text.split("/")):
        raise OutputError(f"{field} is too long ({len(text)} characters); allowed: at most {MAX_PATH_CHARS}, "
                          f"and at most {MAX_NAME_CHARS} per name")
    return Path(text)


def writable_ancestor(path: Path, where: str) -> Path:
    """The deepest existing ancestor of ``path`` (or itself), which must be a folder this process can write in: the
    missing ones below it are created later. OutputError naming ``where`` otherwise (a file, a dangling or looping
    symlink, no permission)."""
    anc = path.absolute()
    while not os.path.lexists(anc):
        anc = anc.parent
    try:
        is_dir = stat.S_ISDIR(os.stat(anc).st_mode)
    except OSError as exc:
        raise OutputError(f"{where}: {str(anc)!r} cannot be used: {exc.strerror}") from None
    if not is_dir:
        raise OutputError(f"{where}: {str(anc)!r} is not a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise OutputError(f"{where}: {str(anc)!r} is not writable")
    return anc


def _read_marker(folder: Path) -> dict[str, Any] | None:
    """The marker of a folder this tool wrote, or None when there is none (or it is not ours)."""
    p = folder / MARKER
    try:
        if not stat.S_ISREG(os.lstat(p).st_mode):
            return None
        doc = json.loads(read_capped(p, "marker", MARKER_MAX_BYTES, OutputError))
    except (OSError, OutputError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("tool") != "f18-sil" or not isinstance(doc.get("files"), list):
        return None
    if not all(isinstance(f, str) and f and not f.startswith("/") and ".." not in f.split("/")
               for f in doc["files"]):
        return None
    return doc


def files_below(folder: Path) -> set[str]:
    """The files below ``folder``, relative, without following symlinks (a symlink to a folder counts as a file)."""
    files = set()
    for root, dnames, fnames in os.walk(folder, followlinks=False):
        rel = os.path.relpath(root, folder)
        for n in [d for d in dnames if os.path.islink(os.path.join(root, d))] + fnames:
            files.add(os.path.normpath(os.path.join(rel, n)))
    return files


def _remove_listed(folder: Path, files: list[str]) -> None:
    """Remove exactly ``files`` (and then the folders they leave empty) below a folder the tool wrote."""
    for f in sorted(set(files) | {MARKER}):
        try:
            os.unlink(folder / f)
        except FileNotFoundError:
            pass
    for root, dnames, _ in os.walk(folder, topdown=False, followlinks=False):  # deepest first
        for d in dnames:
            try:
                os.rmdir(os.path.join(root, d))
            except OSError:
                pass
    try:
        os.rmdir(folder)
    except OSError:
        pass


_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2); False where the OS does not offer it."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD = -100
    rc = fn(AT_FDCWD, os.fsencode(str(a)), AT_FDCWD, os.fsencode(str(b)), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


class OutputDir:
    """An output folder of this tool, written atomically (see the module text).

    ``check()`` runs the refusals (call it before the run); ``with out as tmp:`` yields the folder to write into;
    the files written there are listed in the marker and the folder is moved into place when the block ends
    without an exception. On an exception the temporary folder (ours) is removed and ``path`` is untouched."""

    def __init__(self, path: str, field: str, overwrite: bool = False, kind: str = "result") -> None:
        self.field = field
        self.path = check_path_text(path, field)
        self.overwrite = overwrite
        self.kind = kind
        self._tmp: Path | None = None
        self._old_files: list[str] | None = None

    def check(self) -> OutputDir:
        """Refuse, with an OutputError naming the field, anything this tool may not write; create nothing."""
        p = self.path
        try:
            st = os.lstat(p)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            raise OutputError(f"{self.field} = {str(p)!r} cannot be used: {exc.strerror}") from None
        if st is not None:
            if stat.S_ISLNK(st.st_mode):
                raise OutputError(f"{self.field} = {str(p)!r} is a symbolic link; allowed: a new folder, an empty "
                                  "one, or a previous result of f18-sil (with --overwrite)")
            if not stat.S_ISDIR(st.st_mode):
                raise OutputError(f"{self.field} = {str(p)!r} exists and is not a folder")
            try:
                entries = os.listdir(p)
            except OSError as exc:
                raise OutputError(f"{self.field} = {str(p)!r} cannot be listed: {exc.strerror}") from None
            if entries:
                marker = _read_marker(p)
                if marker is None:
                    raise OutputError(f"{self.field} = {str(p)!r} exists, is not empty and is not a result of "
                                      "f18-sil; allowed: a new folder, an empty one, or a previous result (with "
                                      "--overwrite). Nothing was written")
                if not self.overwrite:
                    raise OutputError(f"{self.field} = {str(p)!r} holds a previous result of f18-sil; give "
                                      "--overwrite to replace it. Nothing was written")
                files = files_below(p)
                foreign = sorted(files - set(marker["files"]) - {MARKER})
                if foreign:
                    raise OutputError(f"{self.field} = {str(p)!r} holds files f18-sil did not write "
                                      f"({foreign[:5]}{' ...' if len(foreign) > 5 else ''}); refusing to replace "
                                      "it. Nothing was written")
                self._old_files = list(marker["files"])
        writable_ancestor(p.absolute().parent, f"{self.field} = {str(p)!r}")  # missing folders are made at the end
        return self

    def __enter__(self) -> Path:
        self.check()
        parent = self.path.absolute().parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=parent))
        except OSError as exc:
            raise OutputError(f"{self.field} = {str(self.path)!r} cannot be created: {exc.strerror}") from None
        return self._tmp

    def __exit__(self, typ: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        tmp = self._tmp
        assert tmp is not None
        if typ is not None:
            self._discard(tmp)
            return
        try:
            files = files_below(tmp)
            write_marker(tmp, self.kind, sorted(files - {MARKER}))
            self._install(tmp)
        except BaseException:
            self._discard(tmp)
            raise

    def _discard(self, tmp: Path) -> None:
        """Remove the temporary folder of this run (ours: made by mkdtemp) and what we wrote into it."""
        files = files_below(tmp)
        _remove_listed(tmp, sorted(files))

    def _install(self, tmp: Path) -> None:
        p = self.path
        if self._old_files is None:
            try:
                os.replace(tmp, p)  # onto nothing, or onto an empty folder
                return
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
                raise OutputError(f"{self.field} = {str(p)!r} was filled by someone else during the run; the "
                                  f"result is left in {str(tmp)!r}") from None
        # a previous result of ours, checked again now: exchange it with the new one, then remove its files
        marker = _read_marker(p)
        if marker is None or sorted(marker["files"]) != sorted(self._old_files):
            raise OutputError(f"{self.field} = {str(p)!r} changed during the run; the result is left in "
                              f"{str(tmp)!r}")
        if _exchange(tmp, p):
            _remove_listed(tmp, self._old_files)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".old", dir=p.absolute().parent))
        os.rmdir(old)
        os.replace(p, old)
        os.replace(tmp, p)
        _remove_listed(old, self._old_files)


def write_marker(folder: Path, kind: str, files: list[str]) -> None:
    """The marker of a folder this tool wrote: which files are its own (only those are ever replaced)."""
    doc = {"tool": "f18-sil", "kind": kind, "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "files": files}
    (folder / MARKER).write_text(json.dumps(doc, indent=1) + "\n")


class OutputFiles:
    """Files this tool writes into a shared folder (docs/), a folder new, empty or marked as holding results of this
    tool: a file may be written when it is new, or when the folder's marker lists it as written by this tool and
    ``overwrite`` is given. ``check(names)`` refuses before a
    run; ``write_text``/``write_bytes`` write each file atomically (a sibling, then a rename) and list it."""

    def __init__(self, folder: str, field: str, overwrite: bool = False, kind: str = "study",
                 folder_must_be_ours: bool = True) -> None:
        self.folder = check_path_text(folder, field)
        self.field = field
        self.overwrite = overwrite
        self.kind = kind
        self.folder_must_be_ours = folder_must_be_ours

    @classmethod
    def for_file(cls, path: str, field: str, overwrite: bool = False, kind: str = "file") -> tuple[OutputFiles, str]:
        """One output file (``--out FILE``): a new file in any folder, or a file this tool wrote before (listed in
        the folder's marker) with ``overwrite``. Returns (the writer, the file's name)."""
        p = check_path_text(path, field)
        if not p.name or p.name in (".", ".."):
            raise OutputError(f"{field} = {path!r} names no file")
        return cls(str(p.parent), field, overwrite, kind, folder_must_be_ours=False), p.name

    def _listed(self) -> set[str]:
        m = _read_marker(self.folder)
        return set(m["files"]) if m else set()

    def check(self, names: list[str]) -> None:
        if os.path.lexists(self.folder) and (os.path.islink(self.folder) or not self.folder.is_dir()):
            raise OutputError(f"{self.field} = {str(self.folder)!r} exists and is not a folder")
        listed = self._listed()
        if self.folder_must_be_ours and self.folder.is_dir() and not listed and os.listdir(self.folder):
            raise OutputError(f"{self.field} = {str(self.folder)!r} exists, is not empty and holds no result of "
                              "f18-sil; allowed: a new folder, an empty one, or one of a previous study. Nothing "
                              "was written")
        for n in names:
            p = self.folder / n
            if os.path.lexists(p):
                if n not in listed:
                    raise OutputError(f"{self.field}: {str(p)!r} exists and was not written by f18-sil; refusing "
                                      "to overwrite it. Nothing was written")
                if not self.overwrite:
                    raise OutputError(f"{self.field}: {str(p)!r} is a previous result; give --overwrite to replace "
                                      "it. Nothing was written")
                if os.path.islink(p) or not os.path.isfile(p):
                    raise OutputError(f"{self.field}: {str(p)!r} is not a regular file; refusing to replace it")

    def write_bytes(self, name: str, data: bytes) -> Path:
        self.check([name])
        p = self.folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        try:
            os.fchmod(fd, 0o644)  # mkstemp's 0600 is for the temporary name; the result is an ordinary file
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, p)
        except BaseException:
            os.unlink(tmp)
            raise
        listed = self._listed() | {name}
        write_marker(self.folder, self.kind, sorted(listed))
        return p

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode())
