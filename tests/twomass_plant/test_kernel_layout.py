"""The plant kernel's struct and state layout agree with the dataclass and the C header."""

from __future__ import annotations

import ctypes
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import twomass_plant
from twomass_plant import PlantParams, dynamics
from twomass_plant.kernels import LIB, NOT_IN_KERNEL, PlantStruct, plant_struct

HEADER = Path(twomass_plant.__file__).parent / "csrc" / "plant_kernels.h"
C_TYPES = {"double": ctypes.c_double, "int64_t": ctypes.c_int64}
PY_TO_C = {float: "double", int: "int64_t"}


def header_struct(name: str) -> list[tuple[str, str]]:
    """(member, C type) of ``struct name`` in the header, in order."""
    body = re.search(rf"struct {name} \{{(.*?)\}};", HEADER.read_text(), re.S)
    assert body is not None
    return [(m, t) for t, m in re.findall(r"^\s*(\w+)\s+(\w+);", body.group(1), re.M)]


def test_struct_matches_the_dataclass() -> None:
    """PlantStruct is the PlantParams fields the kernel reads, same names, order and types."""
    fields = [f for f in dataclasses.fields(PlantParams) if f.name not in NOT_IN_KERNEL]
    assert [n for n, _ in PlantStruct._fields_] == [f.name for f in fields]  # type: ignore[misc]
    for (name, ctype), f in zip(PlantStruct._fields_, fields, strict=True):  # type: ignore[misc]
        assert ctype is C_TYPES[PY_TO_C[type(f.default)]], name
    assert set(NOT_IN_KERNEL) <= {f.name for f in dataclasses.fields(PlantParams)}


def test_struct_matches_the_header() -> None:
    """struct tm_plant_params in the header has the Structure's members, and its size."""
    members = header_struct("tm_plant_params")
    assert [(n, C_TYPES[t]) for n, t in members] == list(PlantStruct._fields_)
    assert LIB.tm_plant_params_size() == ctypes.sizeof(PlantStruct)


def test_state_enum_matches_dynamics() -> None:
    """enum tm_state lists the state in the order of dynamics.X_*."""
    body = re.search(r"enum tm_state \{(.*?)\};", HEADER.read_text(), re.S)
    assert body is not None
    names = re.findall(r"^\s*TM_(\w+),?", body.group(1), re.M)
    assert names[-1] == "NX" and len(names) - 1 == dynamics.N_STATE
    for i, name in enumerate(names[:-1]):
        assert getattr(dynamics, f"X_{name}") == i


def test_struct_holds_the_values() -> None:
    """plant_struct copies every kernel field unchanged, integers as integers."""
    p = dataclasses.replace(PlantParams(), Tc=0.0031, substeps=7, ppr=1024)
    s = plant_struct(p)
    for name, _ in PlantStruct._fields_:  # type: ignore[misc]
        assert getattr(s, name) == getattr(p, name), name
    assert isinstance(s.substeps, int) and s.ppr == 1024


def test_plant_imports_no_controller() -> None:
    """twomass_plant (kernel included) loads without twomass_control: no upward import."""
    code = ("import sys, twomass_plant.plant, twomass_plant.dynamics; "
            "sys.exit(int(any(m.startswith('twomass_control') for m in sys.modules)))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
    for src in HEADER.parent.iterdir():
        includes = set(re.findall(r'#include\s+[<"]([^>"]+)[>"]', src.read_text()))
        assert includes <= {"math.h", "stddef.h", "stdint.h", "plant_kernels.h"}, src.name
