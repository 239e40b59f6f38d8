"""``python -m onboard COMMAND ...``: the onboard command line."""

from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommand -> module with ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS = {
    "forward": ("onboard.cli.forward", "simulate a penetration with the forward model"),
    "analyze": ("onboard.cli.analyze", "soil reports from a recorded trace CSV"),
    "recordings": ("onboard.cli.recordings", "list recorded impacts, export one as a trace CSV"),
    "report": ("onboard.cli.report", "draw one recorded impact as a PNG"),
    "run": ("onboard.cli.run", "run the onboard service (MAVLink component, soil reports)"),
    "demo": ("onboard.cli.demo", "board, service and ground station on loopback: drops and reports"),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m onboard", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    for name, (modname, helptext) in COMMANDS.items():
        mod = importlib.import_module(modname)
        mod.add_arguments(sub.add_parser(name, help=helptext, description=helptext))
        modules[name] = mod
    args = parser.parse_args(argv)
    return int(modules[args.command].run(args))


if __name__ == "__main__":
    sys.exit(main())
