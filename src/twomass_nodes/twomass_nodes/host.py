"""``twomass-nodes``: several sample nodes in one process, on one events executor.

    twomass-nodes --node twomass-plant --ros-args -r __node:=plant --params-file P.yaml \\
                  --node twomass-controller --ros-args -r __node:=controller ...

Each ``--node EXECUTABLE --ros-args ...`` builds the node class behind that console
script with exactly those ROS arguments (its own name, namespace, parameter file and
remappings, as if it were its own process). All of them share one executor and one
loop (``spin_together``): a message between two of them then costs about 70 us instead
of 230 us across processes (docs/platform.md), which is what a lockstep graph's
critical path plant -> estimator -> controller -> plant is bound by. The process ends
when any of its nodes ends (the plant after its last sample), with that node's code.

The launcher starts this for the nodes a graph file gives the same ``process``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from twomass_nodes.executor import SpinningNode, run_nodes
from twomass_nodes.sample_node import SampleNode, spin_together

__all__ = ["HOSTABLE", "main", "parse"]

PROG = "twomass-nodes"


def _plant(**kw: Any) -> SampleNode:
    from twomass_nodes.plant import PlantNode

    return PlantNode(**kw)


def _reference(**kw: Any) -> SampleNode:
    from twomass_nodes.reference import ReferenceNode

    return ReferenceNode(**kw)


def _controller(**kw: Any) -> SampleNode:
    from twomass_nodes.controller import ControllerNode

    return ControllerNode(**kw)


def _estimator(**kw: Any) -> SampleNode:
    from twomass_nodes.estimator import EstimatorNode

    return EstimatorNode(**kw)


# Console scripts whose node can share a process: the sample nodes (same loop).
HOSTABLE: dict[str, Callable[..., SampleNode]] = {
    "twomass-plant": _plant, "twomass-reference": _reference,
    "twomass-controller": _controller, "twomass-estimator": _estimator}


def parse(argv: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``--node EXE --ros-args ...`` groups -> [(EXE, ROS arguments)]; ValueError if bad."""
    out: list[tuple[str, list[str]]] = []
    for tok in argv:
        if tok == "--node":
            out.append(("", []))
        elif not out:
            raise ValueError(f"expected --node EXECUTABLE --ros-args ..., got {tok!r}")
        elif not out[-1][0]:
            if tok not in HOSTABLE:
                raise ValueError(f"cannot host {tok!r} (expected one of: "
                                 f"{', '.join(HOSTABLE)})")
            out[-1] = (tok, [])
        else:
            out[-1][1].append(tok)
    if not out or any(not exe for exe, _ in out):
        raise ValueError("expected --node EXECUTABLE --ros-args ... (at least once)")
    return out


def _spin(nodes: Sequence[SpinningNode], executor: Any) -> int:
    return spin_together([n for n in nodes if isinstance(n, SampleNode)], executor)


def main(argv: Sequence[str] | None = None) -> None:
    """Console script ``twomass-nodes``."""
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        groups = parse(args)
    except ValueError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)

    def factory(exe: str, ros_args: list[str]) -> Callable[[], SpinningNode]:
        # Node-local arguments only: the global ones would apply to every node here.
        return lambda: HOSTABLE[exe](cli_args=ros_args, use_global_arguments=False)

    sys.exit(run_nodes([factory(exe, ra) for exe, ra in groups], _spin, prog=PROG,
                       args=[PROG]))
