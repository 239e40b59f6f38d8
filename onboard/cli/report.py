"""``python -m onboard report FILE.mcap --out impact.png``: draw one recorded impact."""

from __future__ import annotations

import argparse
import sys

from onboard.errors import RecordingError
from onboard.plot import PlotUnavailable, render_impact_png
from onboard.recorder import read_recording


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE.mcap", help="a recording")
    p.add_argument("--out", required=True, metavar="IMPACT.png", help="the PNG to write")
    p.add_argument("--width", type=int, default=1600, help="width in pixels (default 1600)")
    p.add_argument("--height", type=int, default=900, help="height in pixels (default 900)")
    p.add_argument("--dpi", type=int, default=100, help="dots per inch (default 100)")


def _err(msg: str) -> int:
    sys.stderr.write(f"error: {msg}\n")
    return 2


def run(args: argparse.Namespace) -> int:
    for name in ("width", "height", "dpi"):
        if not 16 <= getattr(args, name) <= 20000:
            return _err(f"--{name}: must be between 16 and 20000, got {getattr(args, name)}")
    try:
        contents = read_recording(args.file)
    except RecordingError as e:
        return _err(str(e))
    if contents.report is None:
        return _err(f"{args.file}: no soil report in this recording")
    try:
        render_impact_png(args.out, contents.report, contents.trace, contents.fit,
                          args.width, args.height, args.dpi)
    except PlotUnavailable as e:
        return _err(str(e))
    except OSError as e:
        return _err(f"--out {args.out}: cannot write ({e.strerror})")
    sys.stdout.write(f"wrote {args.out}\n")
    return 0
