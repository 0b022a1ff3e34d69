"""twomass_cli.main: a command that needs torch in a venv without it says what to do."""

from __future__ import annotations

import argparse
import importlib
import sys

import pytest

from twomass_cli.main import main


def test_missing_torch_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    """After `make demo` only (no torch), a torch command ends in one line naming the fix."""
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch: ModuleNotFoundError
    parsed = argparse.Namespace(command="train",
                                func=lambda _args: importlib.import_module("torch"))
    monkeypatch.setattr(argparse.ArgumentParser, "parse_args",
                        lambda self, argv=None: parsed)
    assert main([]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs torch" in err[0] and "make venv" in err[0], err
