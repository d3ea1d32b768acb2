"""A sweep's resume folder ``OUT/.<name>.partial/``: the finished chunks, each in its own file,
written so that a later run can trust what it finds there after any death of this one.

Layout::

    .<name>.partial/
        sweep.json            {"digest": the sweep's digest, "name": ..., "format": ...}
        chunks/
            chunk-00000.npz   one chunk's metrics, and its identity and checksum (below)

Each chunk file is an ``.npz`` (readable with ``numpy.load``) holding the metric columns and a
``__chunk__`` member: JSON with the chunk's identity (the sweep's digest, the chunk's index and
its bounds ``[start, stop)`` in the sample list, a sha256 of its input values) and the sha256 of
the columns it holds. It is written to a temporary file beside, fsynced, renamed over its
name, and the folder fsynced: at every instant a chunk's name holds nothing or a whole chunk,
on disk as well as in the page cache. On reading, a file that is not a whole chunk of this
sweep (truncated, corrupt, from another sweep or another chunking, a symlink or not a regular
file) is removed and its chunk computed again, with a one-line warning.

Symlinks: the resume folder itself must be a real folder (a symlink or a file in its place is
refused: it is not ours to change); inside it every operation goes through descriptors of
folders opened without following symlinks, so nothing is written through a link planted in
it (a symlinked ``chunks/`` is replaced by a real folder, with a warning).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import secrets
import shutil
import stat
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

#: What ``sweep.json`` and every chunk's ``__chunk__`` say they are (a changed layout changes it).
FORMAT = "twbr-sweep-chunks/1"
#: The largest chunk file read [bytes] (a chunk of 10^4 cases and 100 columns holds 8 MB).
MAX_CHUNK_BYTES = 1 << 28
#: The member of a chunk file that holds its identity and checksum.
META = "__chunk__"
_OPEN_DIR = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


def hash_arrays(arrays: Mapping[str, Any]) -> str:
    """sha256 of named arrays: each name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        for part in (name, a.dtype.str, repr(a.shape)):
            h.update(part.encode())
            h.update(b"\0")
        h.update(a.tobytes())
    return h.hexdigest()


def chunk_identity(digest: str, index: int, start: int, values: Mapping[str, Any]) -> dict[str, Any]:
    """What a chunk file must say it is: sweep, index, bounds and a hash of its inputs."""
    rows = len(next(iter(values.values()))) if values else 0
    return {"sweep": digest, "chunk": int(index), "start": int(start), "stop": int(start + rows),
            "inputs": hash_arrays(values)}


def chunk_name(index: int) -> str:
    return f"chunk-{index:05d}.npz"


def encode_chunk(identity: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> bytes:
    """A chunk file's bytes: the columns (float arrays ``(rows,)``) and the ``__chunk__`` member."""
    columns = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    meta = {"format": FORMAT, **identity, "sha256": hash_arrays(columns)}
    buf = io.BytesIO()
    np.savez(buf, **{META: np.array(json.dumps(meta, sort_keys=True))}, **columns)
    return buf.getvalue()


def decode_chunk(fh: Any, identity: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The columns of a chunk file, or :class:`ValueError` saying why it is not this chunk."""
    try:
        with np.load(fh, allow_pickle=False) as z:
            if META not in z.files:
                raise ValueError("not a chunk file (no identity)")
            meta = json.loads(str(z[META][()]))
            columns = {k: z[k] for k in z.files if k != META}
    except ValueError:
        raise
    except Exception as err:  # noqa: BLE001 - zipfile, zlib, EOF, OSError: all mean "not whole"
        raise ValueError(f"truncated or corrupt ({type(err).__name__}: {err})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError("not a chunk file of this twbr")
    if any(meta.get(k) != v for k, v in identity.items()):
        raise ValueError("from another sweep or another chunking")
    if meta.get("sha256") != hash_arrays(columns):
        raise ValueError("checksum mismatch (corrupt)")
    rows = identity["stop"] - identity["start"]
    if any(a.shape != (rows,) for a in columns.values()):
        raise ValueError("wrong number of rows")
    return columns


def _fsync_dir(fd: int) -> None:
    with contextlib.suppress(OSError):  # some file systems cannot fsync a folder
        os.fsync(fd)


def write_durably(dir_fd: int, name: str, data: bytes) -> None:
    """``data`` to ``name`` in the folder ``dir_fd``: temporary file, fsync, rename, fsync folder.

    The file gets the permissions the umask gives (as ``open`` would); a failure or an
    interruption removes the temporary file and leaves ``name`` as it was.
    """
    tmp = f".{name}.{secrets.token_hex(6)}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0),
                 0o666, dir_fd=dir_fd)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
        raise
    _fsync_dir(dir_fd)


def _read_regular(dir_fd: int, name: str, limit: int) -> bytes | None:
    """The bytes of a regular file ``name`` in ``dir_fd`` (not followed if a symlink); ``None``
    if there is none; :class:`ValueError` if it is something else or over ``limit`` bytes."""
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0),
                     dir_fd=dir_fd)
    except FileNotFoundError:
        return None
    except OSError as err:
        raise ValueError(f"cannot be opened as a file ({err.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("not a regular file")
        if st.st_size > limit:
            raise ValueError(f"{st.st_size} bytes, more than a chunk can hold")
        return fh.read()


def _is_temp(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


class ResumeFolder:
    """``out/.<name>.partial/`` of one sweep (``digest``); ``warn`` receives one-line warnings.

    Use: :meth:`check` (before anything is written), then as a context manager (``with``) that
    opens or rebuilds it, then :meth:`load` / :meth:`save` chunks, :meth:`remove` at the end.
    """

    def __init__(self, out: Path, name: str, digest: str, warn: Callable[[str], None]) -> None:
        self.path = Path(out) / f".{name}.partial"
        self.name = name
        self.digest = digest
        self.warn = warn
        self._fd: int | None = None  # the resume folder
        self._chunks: int | None = None  # its chunks/ folder

    def check(self) -> None:
        """Refuse a resume folder that is a symlink or not a folder (:class:`InputError`)."""
        try:
            st = os.lstat(self.path)
        except FileNotFoundError:
            return
        what = ("a symlink" if stat.S_ISLNK(st.st_mode) else None if stat.S_ISDIR(st.st_mode)
                else "not a folder")
        if what is not None:
            raise InputError(f"{self.path}: {what}, not the resume folder twbr makes; "
                             "remove it (or choose another --out) to run this sweep")

    def __enter__(self) -> ResumeFolder:
        self.check()
        try:
            self._fd = os.open(self.path, _OPEN_DIR)
        except FileNotFoundError:
            self._fd = self._make()
        except OSError as err:  # replaced by a link or a file since check()
            raise InputError(f"{self.path}: cannot be opened as a folder ({err.strerror}); remove it "
                             "(or choose another --out) to run this sweep") from None
        else:
            if not self._current():
                os.close(self._fd)
                self._fd = None
                shutil.rmtree(self.path)  # ours (a real folder of our name); no link is followed
                self._fd = self._make()
        self._clean(self._fd)
        write_durably(self._fd, "sweep.json",
                      json.dumps({"digest": self.digest, "name": self.name, "format": FORMAT}).encode())
        self._chunks = self._open_chunks()
        self._clean(self._chunks)
        return self

    def __exit__(self, *exc: object) -> None:
        for fd in (self._chunks, self._fd):
            if fd is not None:
                os.close(fd)
        self._chunks = self._fd = None

    def _make(self) -> int:
        os.mkdir(self.path)
        fd = os.open(self.path, _OPEN_DIR)
        parent = os.open(self.path.parent, _OPEN_DIR & ~os.O_NOFOLLOW)
        try:
            _fsync_dir(parent)  # the new folder's entry, durable before chunks are trusted to it
        finally:
            os.close(parent)
        return fd

    def _current(self) -> bool:
        """Whether the folder's ``sweep.json`` names this sweep (its chunks may be resumed)."""
        try:
            stamp = json.loads(_read_regular(self._fd, "sweep.json", 1 << 16) or b"null")
        except ValueError:
            return False
        return (isinstance(stamp, dict) and stamp.get("digest") == self.digest
                and stamp.get("format") == FORMAT)

    def _open_chunks(self) -> int:
        assert self._fd is not None
        try:
            st = os.stat("chunks", dir_fd=self._fd, follow_symlinks=False)
        except FileNotFoundError:
            st = None
        if st is not None and not stat.S_ISDIR(st.st_mode):
            what = "a symlink" if stat.S_ISLNK(st.st_mode) else "not a folder"
            self.warn(f"{self.path / 'chunks'}: {what}, not written by twbr; replaced by a new folder "
                      "(nothing read from it)")
            os.unlink("chunks", dir_fd=self._fd)
            st = None
        if st is None:
            os.mkdir("chunks", dir_fd=self._fd)
            _fsync_dir(self._fd)
        return os.open("chunks", _OPEN_DIR, dir_fd=self._fd)

    @staticmethod
    def _clean(dir_fd: int) -> None:
        """Remove temporary files a killed run left (never a finished chunk)."""
        for name in os.listdir(dir_fd):
            if _is_temp(name):
                with contextlib.suppress(OSError):
                    os.unlink(name, dir_fd=dir_fd)

    def load(self, identity: Mapping[str, Any]) -> dict[str, np.ndarray] | None:
        """The chunk ``identity`` names, if a whole one is kept; else ``None`` (a file that is not
        a whole chunk of this sweep is removed, with a warning)."""
        assert self._chunks is not None
        name = chunk_name(identity["chunk"])
        try:
            data = _read_regular(self._chunks, name, MAX_CHUNK_BYTES)
            if data is None:
                return None
            return decode_chunk(io.BytesIO(data), identity)
        except ValueError as err:
            self.warn(f"{self.path / 'chunks' / name}: {err}; computing that chunk again")
            with contextlib.suppress(OSError):
                os.unlink(name, dir_fd=self._chunks)
            return None

    def save(self, identity: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        """Keep a finished chunk (durably: it survives a kill or a power cut after this returns)."""
        assert self._chunks is not None
        write_durably(self._chunks, chunk_name(identity["chunk"]), encode_chunk(identity, arrays))

    def remove(self) -> None:
        """Remove the resume folder (the sweep's report is in place)."""
        self.__exit__()
        shutil.rmtree(self.path, ignore_errors=True)
