"""``python -m sim_sitl COMMAND ...``: the probe-board simulator's command line."""

from __future__ import annotations

import argparse
import importlib
import sys

from onboard.errors import SoilprobeError

#: Subcommand -> module with ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = {
    "trace": ("sim_sitl.cli_trace", "write a synthetic accelerometer trace CSV and its truth JSON"),
    "hardware": ("sim_sitl.cli_hardware", "simulate the probe board on MAVLink UDP in real time"),
    "replay": ("sim_sitl.cli_replay", "stream recorded impacts (MCAP) or trace CSVs over MAVLink"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim_sitl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    for name, (modname, helptext) in COMMANDS.items():
        mod = importlib.import_module(modname)
        mod.add_arguments(sub.add_parser(name, help=helptext, description=helptext))
        modules[name] = mod
    args = parser.parse_args(argv)
    try:
        return int(modules[args.command].run(args))
    except SoilprobeError as e:  # a command that let one through: still one line, exit 2
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
