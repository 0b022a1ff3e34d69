"""The controller kernel's struct agrees with Gains, ControllerParams and the C header."""

from __future__ import annotations

import ctypes
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

import twomass_control
from twomass_control.controller import (
    KERNEL_PARAMS,
    ControllerParams,
    ControllerStruct,
    Gains,
    SpeedController,
    control_step,
    controller_struct,
    gains,
)
from twomass_control.kernels import LIB

CSRC = Path(twomass_control.__file__).parent / "csrc"


def test_struct_matches_gains_and_params() -> None:
    """ControllerStruct is the Gains fields, then Ts, me_max, Tt of ControllerParams, all double."""
    names = [n for n, _ in ControllerStruct._fields_]  # type: ignore[misc]
    assert names == [*Gains._fields, *KERNEL_PARAMS]
    assert all(t is ctypes.c_double for _, t in ControllerStruct._fields_)  # type: ignore[misc]
    params = [f.name for f in dataclasses.fields(ControllerParams)]
    assert [n for n in params if n in KERNEL_PARAMS] == list(KERNEL_PARAMS)  # dataclass order
    defaults = {f.name: f.default for f in dataclasses.fields(ControllerParams)}
    assert all(isinstance(defaults[n], float) for n in KERNEL_PARAMS)


def test_struct_matches_the_header() -> None:
    """struct tc_controller in the header has the Structure's members, and its size."""
    body = re.search(r"struct tc_controller \{(.*?)\};", (CSRC / "control_kernels.h")
                     .read_text(), re.S)
    assert body is not None
    members = [(m, t) for t, m in re.findall(r"^\s*(\w+)\s+(\w+);", body.group(1), re.M)]
    assert members == [(n, "double") for n, _ in ControllerStruct._fields_]  # type: ignore[misc]
    assert LIB.tc_controller_size() == ctypes.sizeof(ControllerStruct)


def test_struct_holds_gains_and_effective_tracking_time() -> None:
    """The struct carries the gains of eqs. 5-8 unchanged and Tt = KP/KI when Tt = 0."""
    c = ControllerParams(w0=45.0, xi=1.0)
    g = gains(c)
    s = controller_struct(c, g)
    assert (s.KP, s.KI, s.k1, s.k2, s.Ts, s.me_max) == (*g, c.Ts, c.me_max)
    assert s.Tt == g.KP / g.KI
    assert controller_struct(ControllerParams(Tt=0.05), g).Tt == 0.05


def test_control_step_is_the_law_of_eq_9() -> None:
    """One step: me_ref = KP e + x_I - k1 ms with e = w_ref - w1 - k2 (w1 - w2)."""
    ctrl = SpeedController(ControllerParams())
    g = ctrl.gains
    e = 0.1 - 0.02 - g.k2 * (0.02 - 0.01)
    assert ctrl.step(0.1, 0.02, 0.01, 0.3) == g.KP * e + 0.0 - g.k1 * 0.3
    assert ctrl.integ[0] == ctrl.params.Ts * (g.KI * e)
    integ = np.zeros(1)
    assert control_step(ctrl.struct, integ, 0.1, 0.02, 0.01, 0.3) == g.KP * e - g.k1 * 0.3


def test_control_imports_nothing_of_the_plant() -> None:
    """twomass_control (kernel included) loads without twomass_plant."""
    code = ("import sys, twomass_control.controller; "
            "sys.exit(int(any(m.startswith('twomass_plant') for m in sys.modules)))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
    for src in CSRC.iterdir():
        includes = set(re.findall(r'#include\s+[<"]([^>"]+)[>"]', src.read_text()))
        assert includes <= {"math.h", "stddef.h", "control_kernels.h"}, src.name
