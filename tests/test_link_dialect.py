"""The dialect: XML is the source, the committed module is what regeneration gives, ids are free."""

from __future__ import annotations

import glob
import xml.etree.ElementTree as ET
from pathlib import Path

import pymavlink
import pytest

from onboard.link import generate
from onboard.link.dialect import soilprobe as dialect

PYMAVLINK_XML_DIR = Path(pymavlink.__file__).parent / "dialects" / "v20"
OUR_IDS = range(59800, 59810)


def _ids(xml: Path) -> tuple[set[int], set[int]]:
    root = ET.parse(xml).getroot()
    msgs = {int(m.get("id", "-1")) for m in root.iter("message")}
    cmds = {
        int(e.get("value", "-1"))
        for en in root.iter("enum") if en.get("name") == "MAV_CMD"
        for e in en.iter("entry")
    }  # fmt: skip
    return msgs, cmds


def test_regeneration_is_byte_identical(tmp_path: Path) -> None:
    out = generate.generate(tmp_path / "soilprobe.py")
    assert out.read_bytes() == generate.DIALECT_PY.read_bytes()


def test_generated_module_ignores_environment() -> None:
    text = generate.DIALECT_PY.read_text(encoding="utf-8")
    assert "os.environ" not in text and "getenv" not in text
    assert dialect.MAVLINK_IGNORE_CRC == 0


def test_included_xml_are_pymavlinks_copies() -> None:
    for name in ("common.xml", "standard.xml", "minimal.xml"):
        ours = (generate.DIALECT_DIR / name).read_bytes()
        assert ours == (PYMAVLINK_XML_DIR / name).read_bytes(), name


def test_our_ids_are_free_in_every_shipped_dialect() -> None:
    xmls = sorted(glob.glob(str(PYMAVLINK_XML_DIR / "*.xml")))
    assert any(x.endswith("all.xml") for x in xmls) and len(xmls) > 10
    for xml in xmls:
        msgs, cmds = _ids(Path(xml))
        assert not msgs & set(OUR_IDS), xml
        assert not cmds & set(OUR_IDS), xml
    ours_msgs, ours_cmds = _ids(generate.DIALECT_XML)
    assert ours_msgs and ours_msgs <= set(OUR_IDS)
    assert ours_cmds and ours_cmds <= set(OUR_IDS)
    assert all(255 < i < 2**16 for i in ours_msgs | ours_cmds)


@pytest.mark.parametrize(
    ("cls", "max_len"),
    [
        (dialect.MAVLink_soilprobe_sample_batch_message, 255),
        (dialect.MAVLink_soilprobe_soil_report_message, 255),
        (dialect.MAVLink_soilprobe_depth_profile_message, 255),
    ],
)
def test_payloads_fit_in_one_frame(cls: type, max_len: int) -> None:
    assert cls.unpacker.size <= max_len  # type: ignore[attr-defined]


def test_fastcrc_is_used() -> None:
    import fastcrc  # noqa: F401  (a dependency: pymavlink is 5-7x slower without it)

    assert dialect.mcrf4xx is not None
    assert dialect.x25crc is dialect._x25crc_fast


def test_main_rejects_bad_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        generate.main(["--output", str(tmp_path / "x.txt")])
    assert exc.value.code == 2
    assert "--output" in capsys.readouterr().err


def test_wire_format_is_pinned() -> None:
    """docs/wire.md states these; a change here breaks every board in the field."""
    batch = dialect.MAVLink_soilprobe_sample_batch_message
    report = dialect.MAVLink_soilprobe_soil_report_message
    assert (batch.id, batch.crc_extra, batch.unpacker.format) == (59800, 141, "<QffHHHH115h")
    # versions 2 and 3 of the report: MAVLink 2 extension fields after the 153 bytes of version 1,
    # which keep their layout and CRC_EXTRA (extensions are outside the CRC), so old receivers
    # read on; version 3's 13 floats follow version 2's 10
    assert (report.id, report.crc_extra, report.unpacker.size) == (59801, 110, 247)
    assert report.unpacker.format == ("<Q" + "I" + "f" * 15 + "II" + "f" * 14 + "B16s" + "BB"
                                      + "f" * 10 + "f" * 13)
    profile = dialect.MAVLink_soilprobe_depth_profile_message
    assert (profile.id, profile.crc_extra, profile.unpacker.format) == (
        59802, 50, "<If20f20f20fHHBBB")
    assert dialect.MAV_CMD_SOILPROBE_DROP_PRESET == 59800
