"""Regenerate onboard/link/dialect/soilprobe.py from soilprobe.xml (the XML is the source).

``python -m onboard.link.generate [--output PATH]``. Runs pymavlink's mavgen (Python3, wire protocol
2.0) on the XML files in the repo, then normalises the output so that it depends on nothing outside
the repo: mavgen's code reads the environment variable MAV_IGNORE_CRC at import, which would let the
environment switch off CRC checks; the committed module has it fixed to 0. mavgen embeds neither
paths nor dates, so the output is byte-identical between runs (tests/test_link_dialect.py checks).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import tempfile
from pathlib import Path

from onboard.errors import LinkError

log = logging.getLogger(__name__)

DIALECT_DIR = Path(__file__).resolve().parent / "dialect"
DIALECT_XML = DIALECT_DIR / "soilprobe.xml"
DIALECT_PY = DIALECT_DIR / "soilprobe.py"

_ENV_LINE = 'MAVLINK_IGNORE_CRC = os.environ.get("MAV_IGNORE_CRC", 0)'
_FIXED_LINE = "MAVLINK_IGNORE_CRC = 0  # soilprobe: fixed, never from the environment"


def normalise(source: str) -> str:
    """The generated module's text with environment-dependent lines replaced."""
    if _ENV_LINE not in source:
        raise LinkError("mavgen output changed: MAV_IGNORE_CRC line not found, update generate.py")
    return source.replace(_ENV_LINE, _FIXED_LINE)


def generate(output: Path, xml: Path = DIALECT_XML) -> Path:
    """Generate the dialect module from ``xml`` into ``output`` (a .py file) and return its path."""
    from pymavlink.generator import mavgen

    with tempfile.TemporaryDirectory() as tmp:
        # The module's DIALECT constant is its file's stem: generate under the final name.
        raw = Path(tmp) / output.name
        opts = mavgen.Opts(str(raw), wire_protocol="2.0", language="Python3", validate=True)
        with contextlib.redirect_stdout(io.StringIO()) as chatter:
            ok = mavgen.mavgen(opts, [str(xml)])
        if not ok or not raw.exists():
            raise LinkError(f"mavgen failed on {xml}: {chatter.getvalue().strip()[-400:]}")
        text = normalise(raw.read_text(encoding="utf-8"))
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    log.info("generated %s from %s", output, xml)
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m onboard.link.generate", description=__doc__)
    parser.add_argument("--output", type=Path, default=DIALECT_PY, help="module to write (.py)")
    parser.add_argument("--xml", type=Path, default=DIALECT_XML, help="dialect XML")
    args = parser.parse_args(argv)
    if args.output.suffix != ".py":
        parser.error("--output: must end in .py")
    if not args.xml.is_file():
        parser.error(f"--xml: no such file: {args.xml}")
    try:
        generate(args.output, args.xml)
    except LinkError as exc:
        parser.exit(2, f"error: {exc}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
