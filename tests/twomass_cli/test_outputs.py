"""Outputs of the CLI: nothing existing is overwritten, followed or half-written."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

from tests.conftest import one_line_error, run_cli
from twomass_common.errors import ConfigError, ModelFileError

SHIPPED = (Path(__file__).resolve().parents[2] / "src" / "twomass_estimators"
           / "twomass_estimators" / "models" / "rig" / "linear_w2.json")


def _md5(p: Path) -> str:
    return hashlib.md5(p.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def step_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small bag: the step scenario on the clean preset."""
    out = tmp_path_factory.mktemp("out") / "step"
    run_cli("simulate", "--scenario", "step", "--plant", "clean", "--out", str(out),
            check=True)
    return out


def test_export_never_replaces_a_fifo_a_link_or_a_file(step_bag: Path, tmp_path: Path) -> None:
    """export --csv onto a FIFO, a link, a dangling link, an existing CSV: refused, unchanged."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    link = tmp_path / "link.csv"
    link.symlink_to(precious)
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "made.csv")
    old = tmp_path / "old.csv"
    old.write_text("older export\n")
    sums = {p: _md5(p) for p in (precious, old)}
    for out, words in ((fifo, "not a regular file"), (link, "symbolic link"),
                       (dangling, "symbolic link"), (old, "already exists")):
        one_line_error(run_cli("bag", "export", str(step_bag), "--csv", str(out)), words)
        if out is not old:  # --force replaces a regular file only
            one_line_error(run_cli("bag", "export", str(step_bag), "--csv", str(out), "--force"),
                      words)
    assert fifo.exists() and not fifo.is_file()
    assert {p: _md5(p) for p in sums} == sums and not (tmp_path / "made.csv").exists()
    run_cli("bag", "export", str(step_bag), "--csv", str(old), "--force", check=True)
    assert old.read_text().startswith("t,")


def test_train_and_prune_refuse_existing_and_linked_outputs(step_bag: Path,
                                                            tmp_path: Path) -> None:
    """train --out EXISTING or a link, prune X --out X: refused before any work."""
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    link = tmp_path / "link.json"
    link.symlink_to(precious)
    model = tmp_path / "model.json"
    shutil.copy(SHIPPED, model)
    sums = {p: _md5(p) for p in (precious, model)}
    train = ["train", "--bag", str(step_bag), "--arch", "linear", "--target", "w2", "--out"]
    one_line_error(run_cli(*train, str(model)), "already exists", "--force")
    one_line_error(run_cli(*train, str(link), "--force"), "symbolic link")
    one_line_error(run_cli("prune", str(model), "--bag", str(step_bag), "--out", str(model)),
              "already exists")
    assert {p: _md5(p) for p in sums} == sums


def test_evaluate_refuses_files_of_an_earlier_evaluation(step_bag: Path, tmp_path: Path) -> None:
    """evaluate --out DIR with a metrics.json there, or a link there: refused, unchanged."""
    out = tmp_path / "ev"
    out.mkdir()
    (out / "metrics.json").write_text("{}\n")
    before = _md5(out / "metrics.json")
    cmd = ["evaluate", "--bag", str(step_bag), "--estimators", "luenberger", "--no-plots",
           "--out"]
    one_line_error(run_cli(*cmd, str(out)), "metrics.json", "already exists")
    (out / "metrics.json").unlink()
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me\n")
    (out / "metrics.json").symlink_to(precious)
    one_line_error(run_cli(*cmd, str(out), "--force"), "symbolic link")
    assert precious.read_text() == "keep me\n"
    linked_dir = tmp_path / "evlink"
    linked_dir.symlink_to(out)
    one_line_error(run_cli(*cmd, str(linked_dir)), "symbolic link")
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert before


def test_evaluate_on_a_full_disk_leaves_nothing(step_bag: Path, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """ENOSPC while the files are written: no metrics.json, no empty estimates.csv."""
    from twomass_estimators.evaluation.evaluate import evaluate_run, write_outputs

    ev = evaluate_run(step_bag, names=["luenberger"])

    def no_space(*_a: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "ev"
    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(ConfigError, match="the disk is full"):
        write_outputs(ev, out, plots=False)
    assert not out.exists()  # the folder it made for them goes too
    monkeypatch.undo()
    files = write_outputs(ev, out, plots=False)
    assert sorted(p.name for p in files) == ["estimates.csv", "metrics.json"]
    assert json.loads((out / "metrics.json").read_text())["estimators"]


def test_model_save_on_a_full_disk_keeps_the_old_model(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """train --out EXISTING --force on a full disk: the old model stays whole."""
    from twomass_estimators.neural import modelfile

    model = modelfile.load(SHIPPED)
    old = tmp_path / "old_model.json"
    shutil.copy(SHIPPED, old)
    before = _md5(old)

    def no_space(*_a: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(ModelFileError, match="the disk is full"):
        modelfile.save(model, old, force=True)
    assert _md5(old) == before and sorted(p.name for p in tmp_path.iterdir()) == [old.name]


def test_bag_outputs_onto_dangling_links_and_empty_names(tmp_path: Path) -> None:
    """simulate --out a dangling link or "": one line naming what was given."""
    link = tmp_path / "dangling"
    link.symlink_to(tmp_path / "target")
    one_line_error(run_cli("simulate", "--scenario", "step", "--out", str(link)), "symbolic link")
    assert not (tmp_path / "target").exists()
    one_line_error(run_cli("simulate", "--scenario", "step", "--out", ""), "output bag ''")
    one_line_error(run_cli("launch", "--scenario", "step", "--record", str(link)), "symbolic link")
    one_line_error(run_cli("bag", "record", "-o", str(link), timeout=60), "symbolic link")
    assert not (tmp_path / "target").exists()


def test_two_bag_writers_of_one_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The loser of two writers of one bag folder gets one BagError, the winner's bag stays."""
    from twomass_bags import bagio
    from twomass_common.errors import BagError

    out = tmp_path / "bag"
    first = bagio.RunWriter(out)
    try:
        with pytest.raises(BagError, match="already exists"):
            bagio.RunWriter(out)
        # Both past the check at the same moment: the folder's creation decides.
        monkeypatch.setattr(bagio, "refuse_existing", lambda *a, **k: None)
        with pytest.raises(BagError, match="another command created it"):
            bagio.RunWriter(out)
    finally:
        first.close()
    assert (out / "metadata.yaml").exists()
