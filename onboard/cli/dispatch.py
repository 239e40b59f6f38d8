"""The ``python -m PACKAGE COMMAND ...`` dispatcher shared by onboard and sim_sitl.

Only the chosen command's module is imported, so that e.g. ``onboard run`` does not pay for the
plotting or demo code at start-up (time and memory on a companion computer).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from types import ModuleType

from onboard.errors import SoilprobeError

#: name -> (module with ``add_arguments(parser)`` and ``run(args) -> int``, one-line help)
Commands = dict[str, tuple[str, str]]


def dispatch(prog: str, description: str | None, commands: Commands,
             argv: list[str] | None = None) -> int:
    args_in = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    chosen: dict[str, ModuleType] = {}
    for name, (modname, helptext) in commands.items():
        p = sub.add_parser(name, help=helptext, description=helptext)
        if args_in and args_in[0] == name:
            mod = importlib.import_module(modname)
            mod.add_arguments(p)
            chosen[name] = mod
    args = parser.parse_args(args_in)
    try:
        return int(chosen[args.command].run(args))
    except SoilprobeError as e:  # a command that let one through: still one line, exit 2
        print(f"error: {e}", file=sys.stderr)
        return 2
