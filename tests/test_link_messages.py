"""Message mapping: sample batches, HIGHRES_IMU, soil reports, named values, STATUSTEXT."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest

from onboard.errors import ConfigError, LinkError
from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.link.transport import MemoryBus
from onboard.report import SoilClass, SoilReport
from onboard.samples import SampleBatch

G = 9.80665


def _wire(tx: MavCodec, rx: MavCodec, msgs: list[Any]) -> list[Any]:
    """Send through a MemoryBus, one frame per datagram, and decode."""
    bus = MemoryBus()
    a, b = bus.endpoint("tx"), bus.endpoint("rx")
    for m in msgs:
        a.send(tx.encode(m))
    out = []
    while (got := b.recv(0.0)) is not None:
        out += rx.decode(got[0])
    return out


@pytest.fixture
def codecs() -> tuple[MavCodec, MavCodec]:
    return MavCodec(1, 158), MavCodec(1, 191)


def _report(**kw: Any) -> SoilReport:
    base: dict[str, Any] = dict(
        impact_id=3, t_contact_s=12.345678, soil_class=SoilClass.FRICTIONAL, class_confidence=0.875,
        impact_velocity_mps=12.25, penetration_depth_m=0.2897, peak_decel_g=142.2,
        duration_s=0.031, rho0_kgm3=1730.0, rho_f_kgm3=1980.5, beta=0.016,
        fractional_density=0.745, sigma_c_pa=12000.0, phi_deg=45.0, grain_size_mm=None,
        cbr=12.5, resilient_modulus_mpa=None,
        intervals={"rho_f_kgm3": [1900.0, 2050.0], "phi_deg": [41.0, 48.5], "beta": [0.01, 0.02]},
        fit_rms_g=1.5, flags=["samples_missing", "fit_poor"], missing_samples=7,
        model_version="paper-1",
    )  # fmt: skip
    base.update(kw)
    return SoilReport(**base)


def _f32(x: float) -> float:
    return float(np.float32(x))


# -- sample batches ------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 57, lm.MAX_SAMPLES_PER_BATCH])
def test_batch_round_trip_exact(codecs: tuple[MavCodec, MavCodec], n: int) -> None:
    tx, rx = codecs
    rng = np.random.default_rng(n)
    counts = rng.integers(-32768, 32768, n).astype(np.int16)
    counts[-1] = 0  # trailing zeros are cut by MAVLink 2; count keeps them
    batch = SampleBatch(t_first_us=2**40 + 17, seq=70000, rate_hz=10000.0, scale_mps2=0.0625,
                        counts=counts)  # fmt: skip
    (msg,) = _wire(tx, rx, [lm.batch_to_msg(tx, batch, sensor_id=2)])
    assert msg.sensor_id == 2
    back = lm.msg_to_batch(msg, recv_time_s=5.5, system_id=msg.get_srcSystem())
    assert back.counts.dtype == np.int16 and np.array_equal(back.counts, counts)
    assert (back.t_first_us, back.seq, back.rate_hz, back.scale_mps2) == (2**40 + 17, 70000 % 65536,
                                                                          10000.0, 0.0625)
    assert (back.recv_time_s, back.system_id) == (5.5, 1)


@pytest.mark.parametrize("tail", [[0], [0, 0, 0], [256], [1, 0], [7], [200], [-3], [0] * 115])
def test_batch_samples_read_from_the_frame_with_the_cut_zeros_put_back(
    codecs: tuple[MavCodec, MavCodec], tail: list[int]
) -> None:
    tx, rx = codecs
    for n in (1, 40, lm.MAX_SAMPLES_PER_BATCH):
        counts = np.r_[np.arange(1, n + 1, dtype=np.int16), tail][-n:].astype(np.int16)
        (msg,) = _wire(tx, rx, [lm.batch_to_msg(tx, SampleBatch(0, 1, 100.0, 0.1, counts))])
        got = lm.msg_to_batch(msg, 0.0, 1).counts
        assert got.size == n and np.array_equal(got, counts)
        assert np.array_equal(got, np.asarray(msg.samples[:n]))  # what pymavlink decoded


def test_batch_frame_is_short_when_partial(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, _ = codecs
    full = SampleBatch(0, 0, 1000.0, 0.01, np.full(115, 257, np.int16))
    part = SampleBatch(0, 0, 1000.0, 0.01, np.full(10, 257, np.int16))
    assert len(tx.encode(lm.batch_to_msg(tx, full))) == 12 + 254
    assert len(tx.encode(lm.batch_to_msg(tx, part))) == 12 + 24 + 2 * 10


def test_batch_limits(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, _ = codecs
    with pytest.raises(LinkError, match="counts"):
        lm.batch_to_msg(tx, SampleBatch(0, 0, 1000.0, 0.01, np.zeros(116, np.int16)))
    bad = tx.mav.soilprobe_sample_batch_encode(0, 0, 0, 0, 3, 0.0, 0.01, [0] * 115)
    with pytest.raises(LinkError, match="rate"):
        lm.msg_to_batch(bad, 0.0, 1)
    bad = tx.mav.soilprobe_sample_batch_encode(0, 0, 0, 0, 200, 100.0, 0.01, [0] * 115)
    with pytest.raises(LinkError, match="count"):
        lm.msg_to_batch(bad, 0.0, 1)


# -- HIGHRES_IMU ---------------------------------------------------------------------------------


def _imu(codec: MavCodec, t_us: int, zacc: float, instance: int = 0, updated: int = 0x7) -> Any:
    m = codec.mav.highres_imu_encode(t_us, 0.1, 0.2, zacc, 0, 0, 0, 0, 0, 0, 0, 0, 0, 20.0, updated,
                                     instance)  # fmt: skip
    return codec.decode(codec.encode(m))[0]


def test_highres_imu_to_sample_sign_axis_instance(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, _ = codecs
    rest = _imu(tx, 1000, -G)
    assert lm.highres_imu_to_sample(rest, "z", 0) == pytest.approx((1000, G))  # +g upright
    assert lm.highres_imu_to_sample(rest, "z", 0, sign=1.0) == pytest.approx((1000, -G))
    assert lm.highres_imu_to_sample(rest, "x", 0, sign=1.0) == pytest.approx((1000, 0.1))
    assert lm.highres_imu_to_sample(rest, "z", 1) is None  # another IMU
    assert lm.highres_imu_to_sample(_imu(tx, 1000, -G, updated=0x3), "z", 0) is None
    with pytest.raises(ConfigError, match="axis"):
        lm.highres_imu_to_sample(rest, "w", 0)


def test_highres_imu_assembler_batches_and_gaps(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, _ = codecs
    asm = lm.HighresImuAssembler(lm.ImuConfig(rate_hz=1000.0, batch_len=50, scale_mps2=0.01))
    times = [1_000_000 + 1000 * i for i in range(120)]
    del times[70]  # one lost sample
    out: list[SampleBatch] = []
    for i, t in enumerate(times):
        out += asm.push(_imu(tx, t + (i % 3) * 100, -G - 0.01 * i), recv_time_s=i * 1e-3)  # jitter
    out += asm.push(_imu(tx, times[-1], 0.0), 1.0)  # duplicate time: dropped
    out += asm.push(_imu(tx, times[-1] + 1000, -G, instance=1), 1.0)  # other IMU: ignored
    last = asm.flush()
    assert last is not None
    out.append(last)
    assert [b.counts.size for b in out] == [50, 20, 49]
    assert [b.seq for b in out] == [0, 1, 2]
    assert [b.t_first_us for b in out] == [1_000_000, 1_050_000 + 100 * (50 % 3), 1_071_000 + 100 * (70 % 3)]
    assert out[0].accel_mps2[0] == pytest.approx(G, abs=0.005)
    assert out[1].accel_mps2[0] == pytest.approx(G + 0.5, abs=0.005)
    assert all(b.rate_hz == 1000.0 and b.system_id == 1 for b in out)
    assert asm.stats["stale"] == 1 and asm.stats["ignored"] == 1 and asm.stats["breaks"] == 1
    assert asm.flush() is None


def test_imu_config_limits() -> None:
    with pytest.raises(ConfigError, match="rate_hz"):
        lm.ImuConfig(rate_hz=2000.0)
    with pytest.raises(ConfigError, match="sign"):
        lm.ImuConfig(sign=0.5)


def test_assembler_clips_and_counts() -> None:
    tx = MavCodec(1, 1)
    asm = lm.HighresImuAssembler(lm.ImuConfig(scale_mps2=0.001, batch_len=2))
    (b,) = asm.push(_imu(tx, 0, -100.0), 0.0) + asm.push(_imu(tx, 1000, 100.0), 0.0)
    assert b.counts.tolist() == [32767, -32767] and asm.stats["clipped"] == 2


# -- soil reports --------------------------------------------------------------------------------


def test_report_round_trip(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, rx = codecs
    rep = _report()
    (msg,) = _wire(tx, rx, [lm.report_to_msg(tx, rep)])
    back = lm.msg_to_report(msg)
    assert back.impact_id == 3 and back.soil_class is SoilClass.FRICTIONAL
    assert back.t_contact_s == pytest.approx(12.345678, abs=1e-6)
    assert back.flags == ["samples_missing", "fit_poor"] and back.missing_samples == 7
    assert back.grain_size_mm is None and back.resilient_modulus_mpa is None
    for name in ("class_confidence", "rho0_kgm3", "rho_f_kgm3", "beta", "sigma_c_pa", "phi_deg",
                 "cbr", "fit_rms_g", "penetration_depth_m", "peak_decel_g", "duration_s"):  # fmt: skip
        assert getattr(back, name) == _f32(getattr(rep, name)), name
    assert back.intervals == {k: [_f32(lo), _f32(hi)] for k, (lo, hi) in rep.intervals.items()}
    assert back.model_version == "paper-1"
    assert SoilReport.from_dict(back.to_dict()) == back


def test_report_edge_values(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, rx = codecs
    rep = _report(soil_class=SoilClass.UNKNOWN, flags=["new_flag"], intervals={},
                  model_version="a-very-long-model-version", impact_velocity_mps=math.nan)
    (msg,) = _wire(tx, rx, [lm.report_to_msg(tx, rep)])
    back = lm.msg_to_report(msg)
    assert back.flags == ["other"] and back.intervals == {}
    assert back.model_version == "a-very-long-mode" and math.isnan(back.impact_velocity_mps)
    with pytest.raises(LinkError, match="t_contact_s"):
        lm.report_to_msg(tx, _report(t_contact_s=-1.0))
    assert lm.report_to_msgs(tx, rep)  # the OTHER bit does not overflow NAMED_VALUE_INT


def test_report_to_msgs_for_stock_ground_stations(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, rx = codecs
    msgs = _wire(tx, rx, lm.report_to_msgs(tx, _report()))
    types = [m.get_type() for m in msgs]
    assert types[0] == "SOILPROBE_SOIL_REPORT" and types[-1] == "STATUSTEXT"
    ints = {m.name: m.value for m in msgs if m.get_type() == "NAMED_VALUE_INT"}
    floats = {m.name: m.value for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert list(ints) == list(lm.NAMED_INTS)
    assert ints["IMPACT"] == 3 and ints["SOIL_CLS"] == dialect.SOILPROBE_SOIL_CLASS_FRICTIONAL
    assert ints["MISSING"] == 7
    assert {"SOIL_CLS", "RHO_F", "SIGMA_C", "PHI", "DEPTH", "V_IMP", "CBR"} <= set(ints) | set(floats)
    assert "GRAIN_MM" not in floats and "MR_MPA" not in floats  # None is not sent
    assert floats["SIGMA_C"] == 12000.0 and floats["PHI"] == 45.0
    assert {m.time_boot_ms for m in msgs if m.get_type().startswith("NAMED")} == {12346}
    for name in [*lm.NAMED_FLOATS, *lm.NAMED_INTS]:
        assert re.fullmatch(r"[A-Z0-9_]{1,10}", name), name
    text = "".join(m.text for m in msgs if m.get_type() == "STATUSTEXT")
    assert text.startswith("SOIL#3 frictional 88% v12.2 z0.290 rf1980 sc12.0k phi45.0 cbr12")
    assert "!samples_missing,fit_poor" in text
    severities = {m.severity for m in msgs if m.get_type() == "STATUSTEXT"}
    assert severities == {dialect.MAV_SEVERITY_WARNING}


def test_statustext_chunking(codecs: tuple[MavCodec, MavCodec]) -> None:
    tx, rx = codecs
    (single,) = _wire(tx, rx, lm.statustext_msgs(tx, "short", dialect.MAV_SEVERITY_INFO))
    assert (single.text, single.id, single.chunk_seq) == ("short", 0, 0)
    assert len(lm.statustext_msgs(tx, "x" * 50, 6)) == 1
    long_text = "".join(chr(65 + i % 26) for i in range(120))
    chunks = _wire(tx, rx, lm.statustext_msgs(tx, long_text, 6))
    assert [c.chunk_seq for c in chunks] == [0, 1, 2] and len({c.id for c in chunks}) == 1
    assert chunks[0].id != 0 and all(len(c.text) <= 50 for c in chunks)
    assert "".join(c.text for c in chunks) == long_text
    exact = _wire(tx, rx, lm.statustext_msgs(tx, "y" * 100, 6))
    assert [c.text for c in exact] == ["y" * 50, "y" * 50, ""]  # the empty chunk ends the text
    assert exact[0].id != chunks[0].id
    (accented,) = lm.statustext_msgs(tx, "déjà", 6)
    assert accented.text == "d?j?"


# -- heartbeat and commands ----------------------------------------------------------------------


def test_drop_preset_command_and_ack() -> None:
    from onboard.link import control

    gcs, board = MavCodec(255, 190), MavCodec(1, control.COMPID_BOARD)
    cmd = control.DropPreset(preset_index=2, v0_mps=12.5, confirmation=1)
    (msg,) = _wire(gcs, board, [control.drop_preset_msg(gcs, 1, control.COMPID_BOARD, cmd)])
    assert msg.command == 59800 == control.CMD_DROP_PRESET
    assert control.is_for_me(msg, 1, control.COMPID_BOARD)
    assert not control.is_for_me(msg, 1, control.COMPID_SERVICE)
    assert control.read_drop_preset(msg) == cmd  # gravity 0 on the wire -> None (preset's own)
    (ack,) = _wire(board, gcs, [control.command_ack_msg(board, msg, dialect.MAV_RESULT_ACCEPTED)])
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (59800, 0, 255, 190)
    bad = gcs.mav.command_long_encode(1, 158, 59800, 0, 1.5, 0, 0, 0, 0, 0, 0)
    assert control.read_drop_preset(bad) is None
    (hb,) = _wire(board, gcs, [control.heartbeat_msg(board)])
    assert hb.autopilot == dialect.MAV_AUTOPILOT_INVALID and hb.get_srcComponent() == 158
