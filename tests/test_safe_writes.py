"""What twbr writes and what it refuses to touch: the report marker, the crash-safe swap and its
leftovers, ``--out`` and output paths, names, and interruption by SIGINT, SIGTERM and SIGHUP
(``twbr_cli/run/files.py``). The SIGKILL and SIGTERM tests at random moments are slow."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import random
import shutil
import signal
import stat
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config.scenario import load_scenario
from twbr_cli.config.sweep import load_sweep
from twbr_cli.errors import EXIT_INPUT, EXIT_INTERRUPTED, InputError, Interrupted
from twbr_cli.kinds.base import NAME_MAX
from twbr_cli.run import export as run_export
from twbr_cli.run import files
from twbr_cli.run import paper as run_paper
from twbr_cli.run import scenario as run_scenario

TINY = """\
name: {name}
title: {title}
params: {{base: eq14}}
initial_state: {{x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}}
integration: {{t_end: {t_end}, sample_dt: 0.05}}
cases:
  - id: {case}
    model: modified
  - id: CM
    model: conventional
"""


@pytest.fixture(autouse=True)
def quick_pages(monkeypatch: pytest.MonkeyPatch) -> None:
    """The study page is drawn as a stub here: these tests are about files, not figures (the
    subprocess tests below draw real pages)."""
    monkeypatch.setattr(run_scenario, "render_scenario", lambda result, rows: "<html>study</html>")


def tiny(folder: Path, name: str = "tiny", title: str = "first", t_end: float = 0.2, case: str = "MM",
         file: str | None = None) -> Path:
    path = folder / (file or f"{name}.yaml")
    path.write_text(TINY.format(name=name, title=title, t_end=t_end, case=case), encoding="utf-8")
    return path


def snapshot(root: Path) -> dict[str, tuple[int, bytes | str | None]]:
    """Every entry under ``root`` (not following symlinks): its type and its bytes / link target."""
    out: dict[str, tuple[int, bytes | str | None]] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            st = os.lstat(p)
            kind = stat.S_IFMT(st.st_mode)
            body = (os.readlink(p) if stat.S_ISLNK(st.st_mode) else
                    p.read_bytes() if stat.S_ISREG(st.st_mode) else None)
            out[str(p.relative_to(root))] = (kind, body)
    return out


def fake_report(folder: Path, title: str, marker: bool = True) -> Path:
    """A report folder as twbr writes one (cheap: no simulation)."""
    folder.mkdir()
    (folder / "index.html").write_text(f"<html>{title}</html>")
    (folder / "summary.json").write_text(json.dumps(
        {"schema": 1, "scenario": folder.name, "title": title, "versions": {"twbr": "0.0.9"}}))
    (folder / "trajectory-MM.csv").write_text("t\n0\n")
    if marker:
        files.write_marker(folder, "study")
    return folder


def title_of(final: Path) -> str | None:
    """The title of the complete report at ``final`` (marker, index, summary, every CSV), else None."""
    if not files.is_twbr_report(final):
        return None
    try:
        summary = json.loads((final / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    csvs = [final / f"trajectory-{cid}.csv" for cid in summary.get("cases", {"MM": 0})]
    if not (final / "index.html").is_file() or not all(c.is_file() and c.stat().st_size for c in csvs):
        return None
    return summary["title"]


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# ---- 1. never touch what is not ours


def test_report_folder_holds_the_marker(tmp_path: Path) -> None:
    run_scenario.run_scenario_file(tiny(tmp_path), tmp_path / "out")
    final = tmp_path / "out" / "tiny"
    marker = json.loads((final / files.REPORT_MARKER).read_text())
    assert marker == {"tool": "twbr", "version": files.marker_dict("study")["version"], "kind": "study"}
    assert files.is_twbr_report(final)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["index.html", "tiny"]


def _plant(kind: str, final: Path, elsewhere: Path) -> None:
    if kind == "file":
        final.write_text("my thesis\n")
    elif kind == "folder":
        final.mkdir()
        (final / "notes.txt").write_text("mine")
    elif kind == "folder-with-report-names":  # looks like a report but holds a folder of the user's
        fake_report(final, "x", marker=False)
        (final / "data").mkdir()
    elif kind == "symlink-to-report":  # a twbr report elsewhere, linked in by the user
        fake_report(elsewhere, "elsewhere")
        final.symlink_to(elsewhere)
    elif kind == "symlink-to-folder":
        elsewhere.mkdir()
        (elsewhere / "keep.txt").write_text("keep")
        final.symlink_to(elsewhere)
    elif kind == "dangling-symlink":
        final.symlink_to(elsewhere)
    elif kind == "fifo":
        os.mkfifo(final)


@pytest.mark.parametrize("kind", ["file", "folder", "folder-with-report-names", "symlink-to-report",
                                  "symlink-to-folder", "dangling-symlink", "fifo"])
def test_what_is_not_ours_is_refused_before_any_work(tmp_path: Path, kind: str,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    out.mkdir()
    _plant(kind, out / "tiny", tmp_path / "elsewhere")
    before = snapshot(tmp_path)
    ran = []
    monkeypatch.setattr(run_scenario, "run_scenario", lambda *a, **k: ran.append(1))
    with pytest.raises(InputError) as info:
        run_scenario.run_scenario_file(tiny(tmp_path / "out", file="../s.yaml"), out)
    assert str(out / "tiny") in str(info.value) and "twbr replaces only" in str(info.value)
    assert len(str(info.value).splitlines()) == 1 and not ran
    after = snapshot(tmp_path)
    after.pop("s.yaml")
    assert after == before


def test_refusal_through_the_cli_is_one_line_exit_2(tmp_path: Path) -> None:
    (tmp_path / "tiny").write_text("mine")
    res = CliRunner().invoke(app, ["run", str(tiny(tmp_path, file="s.yaml")), "--out", str(tmp_path)])
    assert res.exit_code == EXIT_INPUT and "Traceback" not in res.output
    assert res.output.strip().splitlines() == [
        f"error: --out: {tmp_path / 'tiny'}: exists and is a file; twbr replaces only report folders it "
        "wrote: move it away or choose another --out"]
    assert (tmp_path / "tiny").read_text() == "mine"


def test_the_scenario_file_itself_is_never_replaced(tmp_path: Path) -> None:
    """``--out`` the scenario's folder and ``name`` its file name."""
    path = tiny(tmp_path, name="s.yaml", file="s.yaml")
    text = path.read_bytes()
    with pytest.raises(InputError, match="s.yaml: exists and is a file"):
        run_scenario.run_scenario_file(path, tmp_path)
    assert path.read_bytes() == text and sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_a_report_folder_holding_a_users_files_is_not_replaced(tmp_path: Path) -> None:
    """A scenario copied into its own earlier report folder (and a notes file beside it) was
    deleted with the old report, the run passing: now refused, naming them, nothing changed."""
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    mine = out / "tiny" / "my-study.yaml"
    mine.write_text((tmp_path / "tiny.yaml").read_text())
    (out / "tiny" / "notes.txt").write_text("mine")
    before = snapshot(out)
    with pytest.raises(InputError) as info:
        run_scenario.run_scenario_file(mine, out)
    assert str(info.value) == (f"--out: {out / 'tiny'}: twbr's report, but it also holds my-study.yaml, "
                               "notes.txt, which twbr did not write and would delete with the old report: "
                               "move them away or choose another --out")
    assert snapshot(out) == before


def test_an_older_twbr_report_without_marker_is_replaced(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    (out / "tiny" / files.REPORT_MARKER).unlink()  # as an older twbr wrote it
    assert files.is_twbr_report(out / "tiny")
    run_scenario.run_scenario_file(tiny(tmp_path, title="second"), out)
    assert title_of(out / "tiny") == "second"


def test_an_older_twbr_sweep_report_is_recognised(tmp_path: Path) -> None:
    folder = tmp_path / "sw"
    folder.mkdir()
    for name in ("index.html", "results.csv", "sweep.yaml"):
        (folder / name).write_text("x")
    (folder / "summary.json").write_text(json.dumps({"sweep": "sw", "samples": 4, "digest": "ab"}))
    assert files.is_twbr_report(folder)
    (folder / "summary.json").write_text(json.dumps({"sweep": "sw"}))  # not what twbr writes
    assert not files.is_twbr_report(folder)


def test_a_user_file_in_an_old_report_makes_it_not_ours(tmp_path: Path) -> None:
    """Without the marker only a report's own files count; with it, the folder is twbr's."""
    old = fake_report(tmp_path / "r", "x", marker=False)
    (old / "notes.txt").write_text("mine")
    assert not files.is_twbr_report(old)
    files.write_marker(old, "study")
    assert files.is_twbr_report(old)
    (old / files.REPORT_MARKER).write_text('{"tool": "other"}')
    assert not files.is_twbr_report(old)


# ---- 2. the swap


def test_the_swap_exchanges_in_one_step_where_the_system_can(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    if files._libc_renameat2() is None:
        pytest.skip("no renameat2 in this C library")
    calls = []
    real = files.renameat2
    monkeypatch.setattr(files, "renameat2", lambda s, d, f: calls.append(f) or real(s, d, f))
    final = tmp_path / "r"
    fake_report(final, "old")
    new = fake_report(tmp_path / ".r.tmp-1-a", "new")
    files.swap_in(new, final)
    assert calls == [files.RENAME_EXCHANGE] and title_of(final) == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


def test_the_swap_falls_back_to_a_symlink_renamed_over(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    monkeypatch.setattr(files, "renameat2", lambda s, d, f: False)  # a system without it
    run_scenario.run_scenario_file(tiny(tmp_path, title="one"), out)
    final = out / "tiny"
    assert final.is_symlink() and os.readlink(final).startswith(".tiny.v-") and title_of(final) == "one"
    first = os.readlink(final)
    run_scenario.run_scenario_file(tiny(tmp_path, title="two"), out)
    assert final.is_symlink() and os.readlink(final) != first and title_of(final) == "two"
    assert sorted(p.name for p in out.iterdir()) == sorted([os.readlink(final), "index.html", "tiny"])
    assert "tiny/index.html" in (out / "index.html").read_text()
    assert ".tiny.v-" not in (out / "index.html").read_text()  # the versioned folder is not listed
    monkeypatch.undo()  # the exchange again: a link twbr made is replaced by a real folder
    run_scenario.run_scenario_file(tiny(tmp_path, title="three"), out)
    assert not final.is_symlink() and title_of(final) == "three"
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "tiny"]


def test_the_fallback_replaces_a_real_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    final = tmp_path / "r"
    fake_report(final, "old")
    monkeypatch.setattr(files, "renameat2", lambda s, d, f: False)
    files.swap_in(fake_report(tmp_path / ".r.tmp-1-a", "new"), final)
    assert final.is_symlink() and title_of(final) == "new" and len(list(tmp_path.iterdir())) == 2


STEPS = ("rename", "replace", "symlink", "unlink", "rmdir")


def _crash_in_child(final: Path, new: Path, step: int, fallback: bool) -> int:
    """Fork; the child swaps ``new`` in and dies (``os._exit``, no clean-up: as SIGKILL) just
    before its ``step``-th file-system call. Returns the child's exit status (0: it finished)."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            count = [0]

            def wrap(fn):
                def call(*a, **k):
                    count[0] += 1
                    if count[0] > step:
                        os._exit(9)
                    return fn(*a, **k)
                return call

            for name in STEPS:
                setattr(os, name, wrap(getattr(os, name)))
            real = files.renameat2
            files.renameat2 = wrap((lambda s, d, f: False) if fallback else real)
            files.swap_in(new, final)
            os._exit(0)
        finally:
            os._exit(1)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


@pytest.mark.parametrize("fallback", [False, True], ids=["exchange", "symlink"])
@pytest.mark.parametrize("before", ["none", "folder", "link"])
def test_a_kill_at_any_step_of_the_swap_leaves_a_whole_report(tmp_path: Path, before: str, fallback: bool) -> None:
    """At every instant the name holds the previous report or the new one; the next run's clean-up
    leaves only the report in place (a previous one left as ``.old-*`` is put back)."""
    if not fallback and files._libc_renameat2() is None:
        pytest.skip("no renameat2 in this C library")
    step = 0
    while True:
        root = tmp_path / f"{step}"
        root.mkdir()
        final = root / "r"
        if before == "folder":
            fake_report(final, "old")
        elif before == "link":
            version = fake_report(root / f".r.v-{dead_pid()}-0", "old")
            final.symlink_to(version.name)
        new = fake_report(root / f".r.tmp-{dead_pid()}-1", "new")
        code = _crash_in_child(final, new, step, fallback)
        assert code in (0, 9)
        window = fallback and before == "folder"  # the one window of the fallback's first swap
        assert title_of(final) in (("old", "new") if before != "none" and not window else (None, "old", "new"))
        files.clean_leftovers(final)
        title = title_of(final)
        assert title in (("old", "new") if before != "none" else (None, "new"))
        left = sorted(p.name for p in root.iterdir())
        expect = (["r"] if title else []) + ([os.readlink(final)] if final.is_symlink() else [])
        assert left == sorted(expect), (step, left)
        if code == 0:
            assert title == "new"
            break
        step += 1
    assert step >= 1  # at least one kill landed inside the swap


def test_leftovers_of_killed_runs_are_cleaned_and_nothing_else(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    dead = dead_pid()
    ours = [fake_report(out / f".tiny.tmp-{dead}-a1", "partial"),
            fake_report(out / f".tiny.old-{dead}-b2", "old"),
            fake_report(out / ".tiny.tmp-abc_1234", "older twbr, no marker", marker=False),
            fake_report(out / f".tiny.v-{dead}-c3", "unused version")]
    (out / f".tiny.del-{dead}-d4").mkdir()  # removed all but ...
    files.write_marker(out / f".tiny.del-{dead}-d4", "study")  # ... its marker
    (out / f".tiny.tmp-{dead}-e5").mkdir()  # killed before its marker was written
    (out / f".tiny.link-{dead}-f6").symlink_to(f".tiny.v-{dead}-c3")
    (out / f".index.html.{dead}-x1y2.tmp").write_text("<html")
    theirs = [out / f".tiny.tmp-{dead}-zz", out / f".tiny.tmp-{os.getppid()}-live", out / f".other.tmp-{dead}-a"]
    theirs[0].mkdir()
    (theirs[0] / "notes.txt").write_text("not a report's file")
    fake_report(theirs[1], "a run still going")
    fake_report(theirs[2], "another name's")
    (out / f".tiny.link-{dead}-g7").symlink_to("/etc")  # not a link twbr makes
    fake_report(out / "tiny", "previous")
    run_scenario.run_scenario_file(tiny(tmp_path, title="new"), out)
    assert title_of(out / "tiny") == "new"
    assert all(not p.exists() for p in ours)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["index.html", "tiny", f".tiny.link-{dead}-g7"] + [p.name for p in theirs])


def test_a_previous_report_left_only_aside_is_put_back(tmp_path: Path) -> None:
    """An older twbr killed between its two renames left ``.<name>.old-*`` and nothing in place."""
    old = fake_report(tmp_path / ".r.old-abcd_123", "old", marker=False)
    (tmp_path / ".r.tmp-efgh_456").mkdir()
    files.clean_leftovers(tmp_path / "r")
    assert not old.exists() and title_of(tmp_path / "r") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


# ---- SIGINT, SIGTERM, SIGHUP


def test_an_interrupted_run_keeps_the_previous_report_and_says_so(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    before = snapshot(out)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_scenario, "run_scenario", interrupted)
    with pytest.raises(Interrupted) as info:
        run_scenario.run_scenario_file(tiny(tmp_path, title="second"), out)
    assert info.value.exit_code == EXIT_INTERRUPTED == 130
    assert str(info.value) == f"interrupted: the previous report {out / 'tiny'} is kept"
    assert snapshot(out) == before
    with pytest.raises(Interrupted, match="nothing written to"):
        run_scenario.run_scenario_file(tiny(tmp_path), tmp_path / "new" / "deep")
    assert not (tmp_path / "new").exists()  # a folder made for an interrupted command is removed


def test_a_signal_during_the_swap_is_held_until_it_is_done(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    real = files.swap_in

    def signalled(new: Path, final: Path) -> None:
        os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the swap
        real(new, final)

    monkeypatch.setattr(files, "swap_in", signalled)
    with pytest.raises(Interrupted) as info:
        run_scenario.run_scenario_file(tiny(tmp_path, title="second"), out)
    assert str(info.value) == f"interrupted: the new report {out / 'tiny'} is in place"
    assert title_of(out / "tiny") == "second" and sorted(p.name for p in out.iterdir()) == ["index.html", "tiny"]



def test_a_signal_after_the_swap_says_the_new_report_is_in_place(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the figure workers stop, the report already swapped in: exit 130, and the
    line says the new report is in place (it is, whole), not that nothing was put in place."""
    from twbr_cli.report import pool

    out, real = tmp_path / "out", pool._Pool.close

    def close(self) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        real(self)

    monkeypatch.setattr(pool._Pool, "close", close)
    monkeypatch.setattr(pool, "default_workers", lambda: 2)
    res = CliRunner().invoke(app, ["run", str(tiny(tmp_path, title="new")), "--out", str(out)])
    assert res.exit_code == EXIT_INTERRUPTED, res.output
    assert res.output.strip().splitlines()[-1] == f"interrupted: the new report {out / 'tiny'} is in place"
    assert title_of(out / "tiny") == "new" and _leftovers(out) == []

# ---- 3. paths


@pytest.mark.parametrize("where", ["file", "devnull", "under-a-file"])
def test_out_that_is_not_a_folder_is_one_line_exit_2(tmp_path: Path, where: str) -> None:
    out = {"file": tmp_path / "f", "devnull": Path(os.devnull), "under-a-file": tmp_path / "f" / "sub"}[where]
    (tmp_path / "f").write_text("mine")
    res = CliRunner().invoke(app, ["run", str(tiny(tmp_path)), "--out", str(out)])
    assert res.exit_code == EXIT_INPUT and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1 and res.output.startswith(f"error: --out: {out}")
    assert (tmp_path / "f").read_text() == "mine"


@contextlib.contextmanager
def immutable(folder: Path) -> Iterator[None]:
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(folder)],
                                                         capture_output=True).returncode:
        pytest.skip("chattr +i not possible here")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)


def test_out_read_only_or_immutable_is_one_line_exit_2_before_any_work(tmp_path: Path,
                                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    out.mkdir()
    ran = []
    monkeypatch.setattr(run_scenario, "run_scenario", lambda *a, **k: ran.append(1))
    with immutable(out):
        with pytest.raises(InputError, match=r"--out: .*out: cannot write there \(Operation not permitted\)"):
            run_scenario.run_scenario_file(tiny(tmp_path), out)
        with pytest.raises(InputError, match="cannot"):
            run_scenario.run_scenario_file(tiny(tmp_path), out / "sub")
    assert not ran and list(out.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_read_only(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir(mode=0o555)
    res = CliRunner().invoke(app, ["run", str(tiny(tmp_path)), "--out", str(out)])
    assert res.exit_code == EXIT_INPUT and "Permission denied" in res.output and list(out.iterdir()) == []


def test_a_write_that_fails_for_the_system_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def erofs(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(files.os, "mkdir", erofs)
    with pytest.raises(InputError, match="cannot write there .Read-only file system"):
        run_scenario.run_scenario_file(tiny(tmp_path), tmp_path)


def test_an_index_page_not_ours_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "site"
    out.mkdir()
    (out / "index.html").write_text("<html>my web site</html>")
    with pytest.raises(InputError, match="index.html: exists and is not a file twbr wrote"):
        run_scenario.run_scenario_file(tiny(tmp_path), out)
    assert sorted(p.name for p in out.iterdir()) == ["index.html"]
    (out / "index.html").unlink()
    (out / "index.html").symlink_to(tmp_path / "target.html")
    with pytest.raises(InputError, match="a symlink"):
        run_scenario.run_scenario_file(tiny(tmp_path), out)
    assert not (tmp_path / "target.html").exists()
    (out / "index.html").unlink()
    (out / "index.html").write_text("<!doctype html>\n<title>twbr · the paper, reproduced</title>")  # older twbr
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    assert '<meta name="generator" content="twbr">' in (out / "index.html").read_text()


def test_reproduce_paper_checks_every_path_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scen = tmp_path / "scen"
    scen.mkdir()
    tiny(scen, name="paper-a")
    tiny(scen, name="paper-b")
    out = tmp_path / "out"
    out.mkdir()
    (out / "ledger.json").write_text('{"mine": true}')
    ran = []
    monkeypatch.setattr(run_paper, "run_scenario_file", lambda *a, **k: ran.append(1))
    with pytest.raises(InputError, match="ledger.json: exists and is not a file twbr wrote"):
        run_paper.reproduce_paper(scen, out)
    (out / "ledger.json").unlink()
    (out / "paper-b").write_text("mine")
    with pytest.raises(InputError, match="paper-b: exists and is a file"):
        run_paper.reproduce_paper(scen, out)
    assert not ran and sorted(p.name for p in out.iterdir()) == ["paper-b"]
    with pytest.raises(InputError):
        run_paper.reproduce_paper(scen, out / "paper-b" / "x")


    def interrupted(*a, **k):
        raise Interrupted("interrupted: nothing written to x")

    monkeypatch.setattr(run_paper, "run_scenario_file", interrupted)
    with pytest.raises(Interrupted, match="interrupted: nothing written to x; no study written; "):
        run_paper.reproduce_paper(scen, tmp_path / "new")
    assert not (tmp_path / "new").exists()  # made for the command, removed when it is interrupted


@pytest.mark.parametrize("target", ["folder", "symlink", "devnull", "missing-folder"])
def test_export_output_is_a_regular_file_or_nothing(tmp_path: Path, target: str) -> None:
    path = {"folder": tmp_path / "d", "symlink": tmp_path / "link.xml", "devnull": Path(os.devnull),
            "missing-folder": tmp_path / "no" / "m.xml"}[target]
    (tmp_path / "d").mkdir()
    (tmp_path / "link.xml").symlink_to(tmp_path / "elsewhere.xml")
    with pytest.raises(InputError, match="--output: "):
        run_export.export_mjcf(tiny(tmp_path), out=path)
    assert not (tmp_path / "elsewhere.xml").exists() and list((tmp_path / "d").iterdir()) == []
    res = CliRunner().invoke(app, ["animate", str(tiny(tmp_path)), "--out", str(tmp_path / "d" / "x" / "a.gif")])
    assert res.exit_code == EXIT_INPUT and "no such folder" in res.output


def test_export_replaces_a_regular_file_and_cleans_its_leftovers(tmp_path: Path) -> None:
    out = tmp_path / "m.xml"
    out.write_text("old")
    stale = tmp_path / f".m.xml.{dead_pid()}-ab12.tmp"
    stale.write_text("<mujoco")
    run_export.export_mjcf(tiny(tmp_path), out=out)
    assert out.read_text().startswith("<mujoco") and not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.xml", "tiny.yaml"]


# ---- 4. names


@pytest.mark.parametrize(("value", "message"), [
    ('"demo\\n"', r"must match [A-Za-z0-9_.-]+ (the whole of it), got 'demo\n'"),
    ('"."', "must not be '.' (it names a folder)"),
    ('".."', "must not be '..' (it names a folder)"),
    ('".hidden"', "must not start with '.' (twbr's temporary files do), got '.hidden'"),
    ("x" * (NAME_MAX + 1), f"must be at most {NAME_MAX} characters (it names files), got {NAME_MAX + 1}"),
    ('"a/b"', "must match [A-Za-z0-9_.-]+ (the whole of it), got 'a/b'"),
])
@pytest.mark.parametrize("key", ["name", "case id", "sweep name", "sweep case"])
def test_names_are_whole_short_and_not_dots(tmp_path: Path, key: str, value: str, message: str) -> None:
    base = tiny(tmp_path, name="base")
    if key in ("name", "case id"):
        path = tmp_path / "s.yaml"
        path.write_text(base.read_text().replace("name: base" if key == "name" else "- id: MM",
                                                 f"name: {value}" if key == "name" else f"- id: {value}"))
        line, where = (1, "name") if key == "name" else (7, "cases[0].id")
        with pytest.raises(InputError) as info:
            load_scenario(path)
    else:
        path = tmp_path / "w.yaml"
        name, case = (value, "MM") if key == "sweep name" else ("w", value)
        path.write_text(f"name: {name}\nbase: base.yaml\ncase: {case}\nsimulation: {{path: single}}\n"
                        "grid: {initial_state.u: [1, 2]}\n")
        line, where = (1, "name") if key == "sweep name" else (3, "case")
        with pytest.raises(InputError) as info:
            load_sweep(path)
    assert str(info.value).splitlines()[0] == f"{path}:{line}: {where}: {message}"


@pytest.mark.parametrize("value", ["index.html", "ledger.json", "Index.HTML"])
@pytest.mark.parametrize("key", ["name", "sweep name"])
def test_a_study_is_not_named_as_the_output_folders_own_files(tmp_path: Path, key: str, value: str) -> None:
    """A study or sweep named index.html or ledger.json ran, then wrote its folder where the
    folder index or the ledger goes and failed with exit 2, half written."""
    base = tiny(tmp_path, name="base")
    if key == "name":
        path = tmp_path / "s.yaml"
        path.write_text(base.read_text().replace("name: base", f"name: {value}"))
        load = load_scenario
    else:
        path = tmp_path / "w.yaml"
        path.write_text(f"name: {value}\nbase: base.yaml\ncase: MM\nsimulation: {{path: single}}\n"
                        "grid: {initial_state.u: [1, 2]}\n")
        load = load_sweep
    with pytest.raises(InputError) as info:
        load(path)
    assert str(info.value).splitlines()[0] == (f"{path}:1: name: must not be {value!r}: the output folder's own "
                               f"{value} is written beside its studies")


def test_reproduce_paper_refuses_two_studies_of_one_name_before_running_either(tmp_path: Path) -> None:
    """Two paper-*.yaml files with the same name: both ran, the second replaced the first's
    report, and the index listed the name twice, both linking to the second."""
    folder = tmp_path / "scenarios"
    folder.mkdir()
    tiny(folder, name="paper-small", file="paper-a.yaml")
    tiny(folder, name="paper-small", t_end=0.1, file="paper-b.yaml")
    out = tmp_path / "out"
    with pytest.raises(InputError) as info:
        run_paper.reproduce_paper(folder, out)
    assert str(info.value) == (f"{folder / 'paper-b.yaml'}:1: name: 'paper-small' is also the name of "
                               f"{folder / 'paper-a.yaml'}; each study is written to its own folder, out/<name>")
    assert not out.exists()


def test_the_longest_name_and_id_make_every_file(tmp_path: Path) -> None:
    name, case = "n" * NAME_MAX, "c" * NAME_MAX
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path, name=name, case=case, file="s.yaml"), out)
    assert (out / name / f"trajectory-{case}.csv").is_file()
    longest = max(len(f".{name}.tmp-{2**22}-{'0' * 10}"), len(f"trajectory-{case}.csv"),
                  len(f".{name}-{case}.gif.{2**22}-{'0' * 8}.tmp"))
    assert longest <= 255


# ---- 5. killed and interrupted for real (slow)


class Run:
    """``twbr run SCENARIO --out OUT`` in a subprocess (``python -m twbr_cli``: the console entry
    point, its signal handlers included); stderr kept in a file."""

    def __init__(self, scenario: Path, out: Path) -> None:
        self.err, self.out = out.parent / "stderr.txt", out.parent / "stdout.txt"
        with open(self.err, "w") as err, open(self.out, "w") as stdout:
            self.proc = subprocess.Popen([sys.executable, "-m", "twbr_cli", "run", str(scenario), "--out",
                                          str(out)], stdout=stdout, stderr=err)

    def wait_for(self, text: str) -> None:
        while text not in self.err.read_text() and self.proc.poll() is None:
            time.sleep(0.01)

    def wait(self) -> int:
        return self.proc.wait()

    def stderr(self) -> str:
        return self.err.read_text()


def _leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith("."))


@pytest.mark.slow
def test_sigkill_at_random_moments_leaves_a_whole_report(tmp_path: Path) -> None:
    """A dozen runs killed (SIGKILL) at moments spread over a run's length, the swap included:
    each time ``out/tiny`` is the previous report or the new one, whole; the next run cleans."""
    out = tmp_path / "out"
    start = time.perf_counter()
    run = Run(tiny(tmp_path, title="v0", t_end=2), out)
    assert run.wait() == 0, run.stderr()
    length = time.perf_counter() - start
    current, rng, seen = "v0", random.Random(13), set()
    # the import, the cases, the report, the swap; then, should the machine's load have moved
    # every kill to one side of the swap, kills early (in the import) or late (after the end)
    delays = [length * (0.15 + 0.95 * rng.random()) for _ in range(12)]
    extra = {True: [length * f for f in (1.5, 3.0, 6.0)], False: [0.02 * length] * 3}
    for seed in range(15):  # 12 random kills, then up to 3 on the side not yet seen
        if seed >= 12:
            missing = {True, False} - seen
            if not missing:
                break
            delays.append(extra[missing.pop()].pop(0))
        title, delay = f"v{seed + 1}", delays[seed]
        run = Run(tiny(tmp_path, title=title, t_end=2), out)
        time.sleep(delay)
        run.proc.kill()
        run.wait()
        now = title_of(out / "tiny")
        assert now in (current, title), (seed, delay, now, _leftovers(out))
        seen.add(now == title)
        current = now
    assert Run(tiny(tmp_path, title="last", t_end=2), out).wait() == 0
    assert title_of(out / "tiny") == "last" and _leftovers(out) == []
    assert seen == {True, False}, "the kills should land both before and after the swap"



@pytest.mark.slow
def test_ctrl_c_while_numba_compiles_is_not_lost(tmp_path: Path) -> None:
    """A first run (empty kernel cache) stopped by Ctrl-C while numba compiles: exit 130 and the
    interrupted line, no traceback. Unheld, a signal during LLVM's work was raised inside
    numba's ctypes callback, printed as "Exception ignored ... KeyboardInterrupt" and lost."""
    out = tmp_path / "out"
    for k, delay in enumerate((0.5, 2.0, 3.5)):  # the compile takes 5-12 s of CPU
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache-{k}"))
        err = tmp_path / "stderr.txt"
        with open(err, "w") as stream:
            proc = subprocess.Popen([sys.executable, "-m", "twbr_cli", "run", str(tiny(tmp_path, t_end=2)),
                                     "--out", str(out)], stdout=subprocess.DEVNULL, stderr=stream, env=env)
        while "running" not in err.read_text() and proc.poll() is None:
            time.sleep(0.01)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        assert proc.wait() == EXIT_INTERRUPTED, err.read_text()
        text = err.read_text()
        assert "Traceback" not in text and "Exception ignored" not in text, text
        assert text.strip().splitlines()[-1].startswith("interrupted: "), text
        assert not (out / "tiny").exists()

@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_sigterm_sighup_at_random_moments_keep_the_previous_report(tmp_path: Path, signum: int) -> None:
    """Each signal while the cases run or the report is drawn: exit 130, one line saying the
    previous report is kept, and it is, byte for byte, with nothing left beside it."""
    out = tmp_path / "out"
    run = Run(tiny(tmp_path, title="v0", t_end=2), out)
    run.wait_for("running")
    start = time.perf_counter()
    assert run.wait() == 0
    length = time.perf_counter() - start  # from the first case's start to the end
    rng, interrupted = random.Random(signum), 0
    for seed in range(6):  # 3 at random moments; then, if every one came after the end (a run
        if seed >= 3 and interrupted:  # faster than the first, timed under load), up to 3 early
            break
        before = snapshot(out / "tiny")
        run = Run(tiny(tmp_path, title=f"v{seed + 1}", t_end=2), out)
        run.wait_for("running")  # the handlers are set by then (the command has started)
        time.sleep(length * (0.8 * rng.random() if seed < 3 else 0.05))
        run.proc.send_signal(signum)
        code = run.wait()
        last = run.stderr().strip().splitlines()[-1]
        if code in (0, -signum) and "report: " in run.out.read_text():
            assert title_of(out / "tiny") == f"v{seed + 1}"  # it finished first (a signal while
            continue  # the interpreter shuts down, its handlers gone, ends it by the signal)
        assert code == EXIT_INTERRUPTED and "Traceback" not in run.stderr(), run.stderr()
        if last == f"interrupted: the new report {out / 'tiny'} is in place":  # after the swap (the
            assert title_of(out / "tiny") == f"v{seed + 1}" and _leftovers(out) == []  # workers' stop)
            continue
        assert last == f"interrupted: the previous report {out / 'tiny'} is kept"
        assert snapshot(out / "tiny") == before and _leftovers(out) == []
        interrupted += 1
    assert interrupted, "no signal landed before the run ended"


def test_a_csv_that_cannot_be_written_fails_the_run_and_keeps_the_previous_report(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The CSVs are written on a thread while the page draws: an error there is the run's error
    all the same (raised in the caller), and the previous report stays."""
    out = tmp_path / "out"
    run_scenario.run_scenario_file(tiny(tmp_path), out)
    before = snapshot(out)

    def full(path: Path, result) -> None:
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(run_scenario, "write_csv", full)
    with pytest.raises(OSError, match="No space left"):
        run_scenario.run_scenario_file(tiny(tmp_path, title="second"), out)
    assert snapshot(out) == before and _leftovers(out) == []
