"""The one way twbr writes its outputs: into a temporary sibling, then moved into place.

Policy (one for every output):

- **Permissions**: folders and files get the permissions the umask gives (as ``mkdir`` and
  ``open`` would).
- **Only ours is replaced.** A report folder holds the marker :data:`REPORT_MARKER`
  (``.twbr-report``, a small JSON: tool, version, kind) from the moment its temporary folder
  is made. ``DIR/<name>`` is replaced only when it is such a folder (:func:`is_twbr_report`),
  or a folder an older twbr wrote (no marker: only regular files named as a report's are, among
  them ``index.html`` and a ``summary.json`` of twbr's). Anything else there (a regular file,
  the scenario file itself, a folder without the marker, a device, a symlink twbr did not make)
  is an :class:`~twbr_cli.errors.InputError` naming the path, before any work, nothing changed.
  A symlinked ``DIR/<name>`` is *refused*, never followed: its target is someone's folder.
- **Crash-safe swap** (:func:`swap_in`): at every instant either the previous report or the new
  one is in place under its name. On Linux the two are exchanged in one step
  (``renameat2(RENAME_EXCHANGE)``, through ctypes); where that is missing (another system, a
  file system without it) the name is a symlink twbr made to a versioned folder
  ``.<name>.v-*`` and a new symlink is renamed over it (atomic as well; the first such swap of
  a real folder has one short window, which the next run repairs, below).
- **Leftovers** of a killed run (``.<name>.tmp-<pid>-*``, ``.<name>.old-<pid>-*``, unused
  ``.<name>.v-*`` and ``.<name>.link-*``) are recognised by name, by a process id that is no
  longer running and by content (the marker, or nothing but a report's files) and removed by
  the next run that writes ``<name>`` (:func:`clean_leftovers`); a previous report found only
  as ``.<name>.old-*`` (killed inside the window above, or by an older twbr between its two
  renames) is put back first.
- **Paths**: everything is written inside ``DIR``, into folders twbr just made; no symlink is
  followed but the ones twbr made. ``DIR`` that is not a folder, or that cannot be written
  (read-only, immutable), is one :class:`~twbr_cli.errors.InputError` line (exit 2), found
  before any work, and a folder twbr created for a refused or interrupted command is removed
  again when it is still empty.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import InputError
from ..process import deferred_interrupts

#: The file every report folder twbr writes holds (JSON: ``tool``, ``version``, ``kind``).
REPORT_MARKER = ".twbr-report"
#: Names of the files a report folder holds (study: index, summary, trajectories; sweep: index,
#: summary, results, the sweep file): how a folder written before the marker is recognised.
_REPORT_FILE = re.compile(r"index\.html|summary\.json|sweep\.yaml|results\.csv"
                          r"|trajectory-[A-Za-z0-9_.-]+\.csv")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None


# ---- the marker


def marker_dict(kind: str) -> dict[str, str]:
    """What :data:`REPORT_MARKER` holds: ``{"tool": "twbr", "version": ..., "kind": kind}``."""
    return {"tool": "twbr", "version": __version__, "kind": kind}


def write_marker(folder: Path, kind: str) -> None:
    """Write :data:`REPORT_MARKER` into ``folder`` (a folder twbr just made)."""
    (folder / REPORT_MARKER).write_text(json.dumps(marker_dict(kind)) + "\n", encoding="utf-8")


def _has_marker(folder: Path) -> bool:
    st = _lstat(folder / REPORT_MARKER)
    if st is None or not stat.S_ISREG(st.st_mode) or st.st_size > 4096:
        return False
    try:
        data = json.loads((folder / REPORT_MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and data.get("tool") == "twbr"


def _foreign_entries(folder: Path) -> list[str] | None:
    """The names in ``folder`` that are not a report's own files (regular files named as a
    report's, or the marker): a user's notes, the scenario file copied in, which replacing the
    folder would delete; None when it cannot be read."""
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except OSError:
        return None
    return [e.name for e in entries if not (e.is_file(follow_symlinks=False)
                                            and (e.name == REPORT_MARKER or _REPORT_FILE.fullmatch(e.name)))]


def _only_report_files(folder: Path) -> bool:
    """``folder`` holds nothing but regular files named as a report's (an empty one too)."""
    return _foreign_entries(folder) == []


def _legacy_report(folder: Path) -> bool:
    """A report folder an older twbr wrote (no marker): only a report's files, among them an
    ``index.html`` and a ``summary.json`` of twbr's (a study's names twbr in ``versions``; a
    sweep's has ``sweep``, ``samples`` and ``digest``)."""
    if not (_only_report_files(folder) and (folder / "index.html").is_file()):
        return False
    try:
        if (folder / "summary.json").stat().st_size > 64 << 20:
            return False
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(summary, dict):
        return False
    versions = summary.get("versions")
    study = "scenario" in summary and isinstance(versions, dict) and "twbr" in versions
    sweep = "sweep" in summary and "samples" in summary and "digest" in summary
    return study or sweep


def _our_link_target(link: Path, name: str | None = None) -> Path | None:
    """The versioned folder ``link`` points to when twbr made the symlink (its target is
    ``.<name>.v-*`` beside it, holding the marker), else None. ``name``: the report's name
    (default: the link's own)."""
    try:
        target = os.readlink(link)
    except OSError:
        return None
    name = link.name if name is None else name
    if not re.fullmatch(rf"\.{re.escape(name)}\.v-\d+-[A-Za-z0-9_]+", target):
        return None
    folder = link.parent / target
    st = _lstat(folder)
    return folder if st is not None and stat.S_ISDIR(st.st_mode) and _has_marker(folder) else None


def is_twbr_report(path: Path | str) -> bool:
    """True when ``path`` is a report folder twbr wrote (marker, or an older twbr's report), or a
    symlink twbr made to one; never follows another symlink."""
    path = Path(path)
    st = _lstat(path)
    if st is None:
        return False
    if stat.S_ISLNK(st.st_mode):
        return _our_link_target(path) is not None
    return stat.S_ISDIR(st.st_mode) and (_has_marker(path) or _legacy_report(path))


def _what(path: Path, st: os.stat_result) -> str:
    if stat.S_ISLNK(st.st_mode):
        return f"a symlink (to {os.readlink(path)}) twbr did not make; it is not followed"
    if stat.S_ISREG(st.st_mode):
        return "a file"
    if stat.S_ISDIR(st.st_mode):
        return f"a folder twbr did not write (no {REPORT_MARKER})"
    return "not a regular file or folder"


def check_replaceable(final: Path | str, option: str = "--out") -> None:
    """Raise :class:`InputError` (naming ``final``) unless ``final`` is absent or twbr's report."""
    final = Path(final)
    st = _lstat(final)
    if st is None:
        return
    if is_twbr_report(final):
        folder = _our_link_target(final) if stat.S_ISLNK(st.st_mode) else final
        foreign = (_foreign_entries(folder) or []) if folder is not None else []
        if not foreign:
            return
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise InputError(f"{option}: {final}: twbr's report, but it also holds {shown}, which twbr did not "
                         "write and would delete with the old report: move them away or choose another --out")
    raise InputError(f"{option}: {final}: exists and is {_what(final, st)}; twbr replaces only report "
                     "folders it wrote: move it away or choose another --out")


def check_output_file(path: Path | str, option: str = "--out") -> None:
    """An output file the user named: absent or a regular file (replaced, as ``-o`` does);
    a folder, a symlink (never written through) or a device is an :class:`InputError`, as is
    a folder to write it in that is missing or not a folder. An empty path is named as empty
    (``Path("")`` would be ``.``, "exists and is a folder")."""
    if isinstance(path, str) and not path:
        raise InputError(f"{option}: '': an empty path, not a file name")
    path = Path(path)
    st = _lstat(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        what = ("a folder" if stat.S_ISDIR(st.st_mode) else
                "a symlink; twbr replaces files, it does not write through links: give its target"
                if stat.S_ISLNK(st.st_mode) else "not a regular file")
        raise InputError(f"{option}: {path}: exists and is {what}")
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"{option}: {parent}: {'no such folder' if not parent.exists() else 'not a folder'}")


# ---- the swap


_AT_FDCWD = -100
RENAME_NOREPLACE, RENAME_EXCHANGE = 1, 2


@cache
def _libc_renameat2() -> Any:
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


def renameat2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False when the system or file system has no such call or
    flag (then the caller falls back), an :class:`OSError` for any other failure."""
    fn = _libc_renameat2()
    if fn is None:
        return False
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


def _sibling(final: Path, tag: str) -> Path:
    """A fresh name ``.<name>.<tag>-<pid>-<random>`` beside ``final`` (nothing made there)."""
    for _ in range(100):
        path = final.parent / f".{final.name}.{tag}-{os.getpid()}-{os.urandom(5).hex()}"
        if _lstat(path) is None:
            return path
    raise FileExistsError(errno.EEXIST, "no free name", str(final))


def remove_report_dir(path: Path, name: str | None = None) -> None:
    """Remove a report folder of twbr's, its marker last (so a half-removed one is still known as
    ours); a symlink twbr made (to ``.<name>.v-*``) is removed with the folder it points to.
    Follows no other link."""
    st = _lstat(path)
    if st is None:
        return
    if stat.S_ISLNK(st.st_mode):
        target = _our_link_target(path, name)
        path.unlink()
        if target is not None:
            remove_report_dir(target)
        return
    for entry in os.scandir(path):
        if entry.name == REPORT_MARKER:
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path / REPORT_MARKER)
    os.rmdir(path)


def _dispose(old: Path, final: Path) -> None:
    """Rename what was the previous report out of the way (``.<name>.del-*``: being removed, never
    put back), then remove it."""
    aside = _sibling(final, "del")
    os.rename(old, aside)
    remove_report_dir(aside, final.name)


def swap_in(new: Path, final: Path) -> None:
    """Put the folder ``new`` (a sibling of ``final``) in place as ``final``, crash-safe: at every
    instant ``final`` names the previous report (if any) or the new one. The previous one, which
    must be twbr's (:func:`check_replaceable`), is removed afterwards."""
    if _lstat(final) is None:
        if renameat2(new, final, RENAME_NOREPLACE):
            return
        _swap_by_link(new, final)
        return
    if renameat2(new, final, RENAME_EXCHANGE):
        _dispose(new, final)  # ``new`` now names the previous report (or twbr's symlink to it)
        return
    _swap_by_link(new, final)


def _swap_by_link(new: Path, final: Path) -> None:
    """Where there is no exchange: ``final`` becomes a symlink to ``.<name>.v-*``, replaced by
    renaming a new symlink over it. Replacing a real folder so is two renames; a kill between them
    leaves the previous report as ``.<name>.old-*``, which :func:`clean_leftovers` puts back."""
    version = _sibling(final, "v")
    os.rename(new, version)
    link = _sibling(final, "link")
    os.symlink(version.name, link)
    st = _lstat(final)
    if st is None or stat.S_ISLNK(st.st_mode):
        old_target = _our_link_target(final) if st is not None else None
        os.replace(link, final)
        if old_target is not None:
            remove_report_dir(old_target)
        return
    aside = _sibling(final, "old")
    os.rename(final, aside)
    try:
        os.replace(link, final)
    except BaseException:
        os.rename(aside, final)
        raise
    _dispose(aside, final)


_LEFTOVER = r"\.{name}\.(tmp|old|del|v|link)-(?:(\d+)-)?[A-Za-z0-9_]+"


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(final: Path | str) -> list[Path]:
    """Remove what killed runs writing ``final`` left beside it; return what was removed.

    Only names of :func:`atomic_folder` / :func:`swap_in` (``.<name>.tmp-*``, ``.old-*``,
    ``.del-*``, ``.v-*``, ``.link-*``; an older twbr's ``.<name>.tmp-*`` and ``.old-*`` too)
    whose process is not running and whose content is twbr's (the marker, or nothing but a
    report's files; a symlink: one to ``.<name>.v-*``) are removed. When
    ``final`` is missing and a complete previous report is left as ``.<name>.old-*``, it is put
    back as ``final`` first.
    """
    final = Path(final)
    pattern = re.compile(_LEFTOVER.format(name=re.escape(final.name)))
    try:
        names = sorted(os.listdir(final.parent))
    except OSError:
        return []
    found = []
    for n in names:
        m = pattern.fullmatch(n)
        if m and not (m.group(2) and _running(int(m.group(2)))):
            found.append((m.group(1), final.parent / n))
    if _lstat(final) is None:
        olds = [p for tag, p in found if tag == "old" and is_twbr_report(p)]
        if olds:
            newest = max(olds, key=lambda p: os.lstat(p).st_mtime)
            os.rename(newest, final)
    current = _our_link_target(final)
    removed = []
    own_link = re.compile(rf"\.{re.escape(final.name)}\.v-\d+-[A-Za-z0-9_]+")
    for _tag, path in found:
        st = _lstat(path)
        if st is None or path == current:
            continue
        if stat.S_ISLNK(st.st_mode):  # a link twbr made: to a ``.<name>.v-*`` beside it
            ours = own_link.fullmatch(os.readlink(path)) is not None
        else:
            ours = stat.S_ISDIR(st.st_mode) and (_has_marker(path) or _only_report_files(path))
        if ours:
            if stat.S_ISLNK(st.st_mode):
                path.unlink()  # the link alone: the folder it names is a leftover of its own
            else:
                remove_report_dir(path)
            removed.append(path)
    return removed


# ---- the folder and file writers


def _created_parents(folder: Path) -> list[Path]:
    """The folders ``mkdir -p folder`` would create, outermost first."""
    missing = []
    p = folder
    while _lstat(p) is None and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing[::-1]


def _remove_if_empty(created: list[Path]) -> None:
    for p in reversed(created):
        try:
            os.rmdir(p)
        except OSError:
            return


def _out_problem(out: Path, err: OSError, option: str) -> InputError:
    return InputError(f"{option}: {out}: cannot write there ({err.strerror or err})")


def check_output_folder(out: Path, option: str = "--out") -> None:
    """:class:`InputError` when ``out`` exists and is not a folder (a file, a device), or is a
    symlink to nowhere; an absent ``out`` is fine (it will be made)."""
    st = os.stat(out) if out.exists() else None
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise InputError(f"{option}: {out}: exists and is not a folder")
    if st is None and _lstat(out) is not None:
        raise InputError(f"{option}: {out}: a dangling symlink")


@contextlib.contextmanager
def output_folder(out: Path | str, option: str = "--out") -> Iterator[Path]:
    """``out`` made if missing (an :class:`InputError` when it is not a folder or cannot be made);
    what this made is removed again, if still empty, when the block fails or is interrupted."""
    out = Path(out)
    check_output_folder(out, option)
    created = _created_parents(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        _remove_if_empty(created)
        raise _out_problem(out, err, option) from None
    try:
        yield out
    except BaseException:
        _remove_if_empty(created)
        raise


def _new_temp_dir(final: Path, kind: str, option: str) -> Path:
    tmp = _sibling(final, "tmp")
    try:
        os.mkdir(tmp, 0o777)  # the umask applies, as for any folder
        try:
            write_marker(tmp, kind)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    except OSError as err:
        raise _out_problem(final.parent, err, option) from None
    return tmp


class FolderWrite:
    """What :func:`atomic_folder` yields: ``path`` to write into; ``swapped`` once in place."""

    def __init__(self, path: Path, final: Path, existed: bool) -> None:
        self.path, self.final, self.existed, self.swapped = path, final, existed, False

    def kept(self) -> str:
        """What is under ``final`` now, in words (for the line an interrupted command prints)."""
        if self.swapped:
            return f"the new report {self.final} is in place"
        if self.existed:
            return f"the previous report {self.final} is kept"
        return f"nothing written to {self.final}"


@contextlib.contextmanager
def report_folder(final: Path | str, kind: str = "report", option: str = "--out") -> Iterator[FolderWrite]:
    """:func:`atomic_folder`, yielding a :class:`FolderWrite` (which says what was kept)."""
    final = Path(final)
    with output_folder(final.parent, option):
        check_replaceable(final, option)
        clean_leftovers(final)
        w = FolderWrite(_new_temp_dir(final, kind, option), final, _lstat(final) is not None)
        try:
            yield w
            with deferred_interrupts():
                check_replaceable(final, option)  # again: something may have moved in meanwhile
                swap_in(w.path, final)
                w.swapped = True
        except BaseException:
            if not w.swapped:
                shutil.rmtree(w.path, ignore_errors=True)
            raise


@contextlib.contextmanager
def atomic_folder(final: Path | str, kind: str = "report") -> Iterator[Path]:
    """Yield a temporary folder beside ``final`` (holding the marker); on success it replaces
    ``final`` by :func:`swap_in`.

    Before anything: ``final`` must be absent or twbr's (:func:`check_replaceable`), its folder
    writable; leftovers of killed runs are cleaned (:func:`clean_leftovers`). On any exception
    (KeyboardInterrupt included) the temporary folder is removed and ``final`` is left as it was.
    ``kind`` is written in the marker (``"study"``, ``"sweep"``...).
    """
    with report_folder(final, kind) as w:
        yield w.path


def _replace_dir(new: Path, final: Path) -> None:
    """Move ``new`` to ``final`` (:func:`swap_in`), after checking ``final`` is twbr's."""
    check_replaceable(final)
    swap_in(new, final)


def _clean_file_leftovers(path: Path) -> None:
    """Remove the temporary siblings :func:`atomic_write` left for ``path`` when killed: regular
    files ``.<name>.<pid>-*.tmp`` of a process no longer running."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.(\d+)-[A-Za-z0-9_]+\.tmp")
    try:
        names = os.listdir(path.parent)
    except OSError:
        return
    for n in names:
        m = pattern.fullmatch(n)
        if m and not _running(int(m.group(1))):
            st = _lstat(path.parent / n)
            if st is not None and stat.S_ISREG(st.st_mode):
                with contextlib.suppress(OSError):
                    os.unlink(path.parent / n)


def atomic_write(path: Path | str, write: Callable[[Path], Any], option: str = "--out") -> None:
    """Call ``write(tmp)`` on a temporary sibling of ``path`` (``.<name>.<pid>-*.tmp``), then
    rename it to ``path``.

    ``path`` must be absent or a regular file (:func:`check_output_file`: never a folder, a
    device, or a symlink, which is not written through); a folder it cannot be written in is an
    :class:`InputError`, said before ``write`` runs. Temporary siblings that killed runs left for
    ``path`` are removed first.
    """
    path = Path(path)
    check_output_file(path, option)
    _clean_file_leftovers(path)
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp")
    except OSError as err:
        raise _out_problem(path.parent, err, option) from None
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; an output file is not
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def written_meanwhile(write: Callable[[], None], name: str = "twbr-write") -> Callable[[], None]:
    """Start ``write()`` on a thread (files whose text is all Python formatting, such as the
    CSVs, written while the page's figures draw on the figure pool and this process would
    otherwise wait); the returned function waits for it and raises what it raised. Call that
    function however the caller's own block ends (``finally``): nothing is written after the
    folder is swapped in or removed."""
    failed: list[BaseException] = []

    def run() -> None:
        try:
            write()
        except BaseException as err:  # noqa: BLE001 - raised again in the caller's thread
            failed.append(err)

    thread = threading.Thread(target=run, name=name)
    thread.start()

    def wait() -> None:
        thread.join()
        if failed:
            raise failed[0]

    return wait


def write_text(path: Path | str, text: str) -> None:
    """``text`` to ``path`` (UTF-8), atomically."""
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def json_safe(value: Any) -> Any:
    """``value`` for strict JSON: a non-finite float at any depth becomes null (a tilt that never
    settles, a run that diverged), and in a mapping the reason goes beside it as
    ``"<key>_reason"`` (kept if the mapping already gives one, e.g. ``E0 = 0``)."""
    if isinstance(value, dict):
        out = {k: json_safe(v) for k, v in value.items()}
        for k, v in value.items():
            if _non_finite(v) and isinstance(k, str) and f"{k}_reason" not in value:
                out[f"{k}_reason"] = f"not a finite number ({float(v)})"
        return out
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if _non_finite(value):
        return None
    return value


def _non_finite(value: Any) -> bool:
    return isinstance(value, (float, np.floating)) and not np.isfinite(value)


def strict_json(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` (value) with ``allow_nan=False``: always valid JSON."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)
