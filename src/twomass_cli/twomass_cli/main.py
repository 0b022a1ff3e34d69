"""``twomass``: the one front door. Each subcommand lives in its own ``cmd_*`` module.

Command modules are imported here, and each imports its library on use, so ``twomass
--help`` and a quick subcommand never pay for torch or rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from twomass_common.dds import use_twomass_profiles
from twomass_common.errors import TwomassError

__all__ = ["main"]

# Modules that each add one subcommand (or a group) with ``register(subparsers)``.
COMMANDS = (
    "twomass_cli.cmd_simulate",
    "twomass_cli.cmd_bag",
    "twomass_cli.cmd_launch",
    "twomass_cli.cmd_topics",
    "twomass_cli.cmd_demo",
    "twomass_cli.cmd_train",
    "twomass_cli.cmd_evaluate",
    "twomass_cli.cmd_bench",
    "twomass_cli.cmd_experiment",
    "twomass_cli.cmd_view",
    "twomass_cli.cmd_report",
    "twomass_cli.cmd_estimator",
    "twomass_cli.cmd_identify",
    "twomass_cli.cmd_scenario",
)


# Commands that start rclpy (for bag: its subcommands that do): the ROS environment is
# checked before, so that a bad one is one line, not a DDS banner.
ROS_COMMANDS = {"launch", "topic", "node", "param", "estimator", "use", "view"}
ROS_BAG_COMMANDS = {"play", "record", "replay"}


def _needs_ros(args: argparse.Namespace) -> bool:
    if args.command == "bag":
        return getattr(args, "bag_command", "") in ROS_BAG_COMMANDS
    return args.command in ROS_COMMANDS


def _readable_output() -> None:
    """Never fail on printing: a path the terminal's encoding lacks is escaped, not fatal."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(errors="backslashreplace")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="twomass", description="Digital twin of a two-mass drive with neural "
        "estimators of the load speed and the shaft torque.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; bad input is one line on stderr and exit code 2."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    use_twomass_profiles()
    _readable_output()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if _needs_ros(args):
            from twomass_common.environment import check_environment

            check_environment()
        return int(args.func(args) or 0)
    except TwomassError as exc:
        print(f"twomass: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader of our output went away (``| head``): not an error of ours.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as exc:
        if isinstance(exc, ModuleNotFoundError) and exc.name == "torch":
            # `make demo` installs no torch: the shipped networks run on numpy.
            print("twomass: error: this command needs torch, which this venv lacks: `make "
                  "venv` installs it (requirements-torch.txt)", file=sys.stderr)
            return 1
        # A fault of ours, not of the input: one line, and the traceback on request.
        if os.environ.get("TWOMASS_DEBUG"):
            raise
        print(f"twomass: internal error: {type(exc).__name__}: {exc} (run again with "
              "TWOMASS_DEBUG=1 for the traceback, and report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
