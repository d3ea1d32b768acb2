"""The shipped scenarios travel with the package: ``twbr scenarios`` lists them, ``twbr
scenarios copy`` writes one out to edit, and a wheel installed elsewhere carries them."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config import shipped
from twbr_cli.config.scenario import load_scenario
from twbr_cli.config.sweep import load_sweep
from twbr_cli.run.paper import BEYOND

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "scenarios").glob("*.yaml"))


def test_a_checkout_reads_its_scenarios_folder() -> None:
    assert shipped.shipped_dir() == ROOT / "scenarios"


def test_list_names_every_shipped_file_with_its_kind_and_title() -> None:
    res = CliRunner().invoke(app, ["scenarios", "--json"])
    assert res.exit_code == 0, res.output
    rows = {r["file"]: r for r in json.loads(res.stdout)}
    assert sorted(rows) == [f.name for f in FILES]
    for f in FILES:
        data = yaml.safe_load(f.read_text())
        row = rows[f.name]
        assert row["name"] == data["name"] and row["title"] == " ".join(data["title"].split())
        if "base" in data:
            assert row["kind"] == "sweep"
            load_sweep(f)
        else:
            kinds = {c.kind.replace("_", " ") for c in load_scenario(f).cases}
            assert row["kind"] == " and ".join(sorted(kinds))
    text = CliRunner().invoke(app, ["scenarios"]).stdout
    assert len(text.splitlines()) == len(FILES)
    assert any(line.split()[:2] == ["paper-closed-loop", "closed"] for line in text.splitlines())


def test_copy_writes_a_file_that_runs_and_refuses_to_overwrite(tmp_path: Path) -> None:
    dest = tmp_path / "mine"
    res = CliRunner().invoke(app, ["scenarios", "copy", "paper-open-loop", str(dest)])
    assert res.exit_code == 0, res.output
    copied = dest / "paper-open-loop.yaml"
    assert copied.read_bytes() == (ROOT / "scenarios" / "paper-open-loop.yaml").read_bytes()
    copied.write_text(copied.read_text() + "# my edit\n")
    res = CliRunner().invoke(app, ["scenarios", "copy", "paper-open-loop", str(dest)])
    assert res.exit_code == 2 and "exists; pass --force" in res.stderr
    assert copied.read_text().endswith("# my edit\n")
    res = CliRunner().invoke(app, ["scenarios", "copy", "paper-open-loop.yaml", str(dest), "--force"])
    assert res.exit_code == 0 and not copied.read_text().endswith("# my edit\n")


def test_copy_never_writes_through_a_symlink_or_over_a_folder(tmp_path: Path) -> None:
    """A target that is a symlink (one to nowhere looks absent) was written through, outside the
    folder, even without --force; a folder in a sweep's base's place stopped the copy halfway."""
    dest, outside = tmp_path / "mine", tmp_path / "someone-elses"
    dest.mkdir()
    (dest / "paper-open-loop.yaml").symlink_to(outside)
    for extra in ([], ["--force"]):
        res = CliRunner().invoke(app, ["scenarios", "copy", "paper-open-loop", str(dest), *extra])
        assert res.exit_code == 2 and "a symlink" in res.stderr and "not written through" in res.stderr
        assert not outside.exists()
    outside.write_text("theirs")
    res = CliRunner().invoke(app, ["scenarios", "copy", "paper-open-loop", str(dest), "--force"])
    assert res.exit_code == 2 and outside.read_text() == "theirs"
    sweep_dest = tmp_path / "sweeps"
    base = yaml.safe_load((ROOT / "scenarios" / "sweep-roa.yaml").read_text())["base"]
    (sweep_dest / base).mkdir(parents=True)
    res = CliRunner().invoke(app, ["scenarios", "copy", "sweep-roa", str(sweep_dest), "--force"])
    assert res.exit_code == 2 and "exists and is not a file" in res.stderr
    assert sorted(p.name for p in sweep_dest.iterdir()) == [base]  # nothing written


def test_copy_of_a_sweep_brings_its_base_scenario(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["scenarios", "copy", "sweep-tolerance", str(tmp_path)])
    assert res.exit_code == 0, res.output
    base = yaml.safe_load((tmp_path / "sweep-tolerance.yaml").read_text())["base"]
    assert (tmp_path / base).is_file()
    assert load_sweep(tmp_path / "sweep-tolerance.yaml").base_path.resolve() == (tmp_path / base).resolve()


def test_copy_of_a_compare_sweep_brings_the_other_sweep_and_both_bases(tmp_path: Path) -> None:
    """``compare:`` names a file as ``base:`` does: the copy loads as the shipped one does."""
    res = CliRunner().invoke(app, ["scenarios", "copy", "sweep-roa-lqr", str(tmp_path)])
    assert res.exit_code == 0, res.output
    data = yaml.safe_load((tmp_path / "sweep-roa-lqr.yaml").read_text())
    other = yaml.safe_load((tmp_path / data["compare"]).read_text())
    assert (tmp_path / data["base"]).is_file() and (tmp_path / other["base"]).is_file()
    spec = load_sweep(tmp_path / "sweep-roa-lqr.yaml")
    assert spec.compare is not None and spec.compare.name == other["name"]


def test_copy_brings_referenced_files(tmp_path: Path) -> None:
    """Any file the YAML names under ``csv:`` or ``base:`` comes along, at its relative path."""
    folder = tmp_path / "shipped"
    (folder / "data").mkdir(parents=True)
    (folder / "data" / "tau.csv").write_text("0,0\n1,1\n")
    (folder / "driven.yaml").write_text("name: driven\ncases:\n  - tau: {tau1: {csv: data/tau.csv}}\n")
    written = shipped.copy_scenario("driven", tmp_path / "out", folder=folder)
    assert written == [tmp_path / "out" / "driven.yaml", tmp_path / "out" / "data" / "tau.csv"]
    assert (tmp_path / "out" / "data" / "tau.csv").read_text() == "0,0\n1,1\n"


def test_unknown_name_is_bad_input(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["scenarios", "copy", "no-such", str(tmp_path)])
    assert res.exit_code == 2 and "no shipped scenario 'no-such'" in res.stderr and "paper-open-loop" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_packaged_copy_is_found_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    packaged, checkout = tmp_path / "pkg", tmp_path / "repo"
    for d in (packaged, checkout):
        d.mkdir()
    (checkout / "a.yaml").write_text("name: a\n")
    monkeypatch.setattr(shipped, "CANDIDATES", (packaged, checkout))
    assert shipped.shipped_dir() == checkout  # nothing packaged: the checkout's
    (packaged / "a.yaml").write_text("name: a\n")
    assert shipped.shipped_dir() == packaged
    monkeypatch.setattr(shipped, "CANDIDATES", (tmp_path / "none",))
    with pytest.raises(Exception, match="no shipped scenarios found"):
        shipped.shipped_dir()


@pytest.mark.slow
@pytest.mark.xdist_group("installed-wheel")
def test_wheel_install_lists_and_reproduces_from_any_folder(installed_wheel) -> None:
    """Build the wheel, install it alone into a new venv whose dependencies come from this
    environment's site-packages (no network, no editable checkout on the path), and run
    ``twbr scenarios`` and ``twbr reproduce-paper`` from an empty folder (the conftest fixture
    ``installed_wheel``; tests/test_ledger.py reads the same reports)."""
    site, where, listed, proc = (installed_wheel.site, installed_wheel.where, installed_wheel.listed,
                                 installed_wheel.reproduced)
    reports = installed_wheel.reports
    assert where.startswith(str(site)), where  # the wheel's package, not the checkout
    assert listed.returncode == 0, listed.stderr
    assert {line.split()[0] for line in listed.stdout.splitlines()} == {
        yaml.safe_load(f.read_text())["name"] for f in FILES}
    assert proc.returncode == 0, proc.stderr
    # the paper's studies, and the beyond-the-paper ones whose optional extra is installed (the
    # wheel's venv sees this environment's packages)
    ran = [f for f in FILES if f.name.startswith("paper-")
           or f.name in BEYOND and importlib.util.find_spec(BEYOND[f.name]) is not None]
    names = sorted(yaml.safe_load(f.read_text())["name"] for f in ran)
    assert sorted(p.name for p in reports.iterdir() if p.is_dir()) == names
    assert (reports / "index.html").is_file()
    # every ledger link lands on a section its study's page has (paper studies keep their anchors)
    book = json.loads((reports / "ledger.json").read_text())
    for claim in book["claims"]:
        page, _, anchor = (claim.get("href") or "").partition("#")
        if anchor:
            assert f'id="{anchor}"' in (reports / page).read_text(), claim["href"]
