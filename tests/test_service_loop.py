"""The service loop over in-memory links with a fake clock: heartbeat, parameters, commands,
forwarding to the board, signing, reports and their recordings."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.detect import DetectorConfig
from onboard.link.codec import MavCodec
from onboard.link.control import COMPID_BOARD, DropPreset, drop_preset_msg, heartbeat_msg
from onboard.link.dialect import soilprobe as dialect
from onboard.link.imu import ImuConfig
from onboard.link.messages import batch_to_msg, msg_to_report
from onboard.link.transport import MemoryBus, MemoryTransport
from onboard.physics import Probe
from onboard.recorder import Recorder, read_recording
from onboard.service.config import ServiceConfig
from onboard.service.identity import IdentityConfig
from onboard.service.links import Links
from onboard.service.loop import ServiceLoop
from onboard.service.params import NAMES, Settings
from onboard.service.service_params import IDENTITY_PARAMS
from onboard.service.signing import make_codecs
from sim_sitl.board import Batcher, Board
from sim_sitl.sensor_presets import get_sensor

PROBE = Probe(8.0, 0.051, 30.0, 0.4, friction_coefficient=0.3, k0=0.5)
KEY = bytes(range(32))
ALL_NAMES = (*NAMES, *(p.name for p in IDENTITY_PARAMS))  # the service's list: the table's, then the ids


class FakeClock:
    def __init__(self) -> None:
        self.t = 500.0

    def __call__(self) -> float:
        return self.t


class Rig:
    """A service with a board endpoint on the probe bus and a GCS endpoint on the GCS bus."""

    def __init__(self, tmp: Path | None = None, key: bytes | None = None,
                 identity: IdentityConfig | None = None) -> None:  # fmt: skip
        self.clock = FakeClock()
        pbus, gbus = MemoryBus(), MemoryBus()
        self.svc_probe, self.board = pbus.endpoint("svc"), pbus.endpoint("board")
        self.svc_gcs, self.gcs = gbus.endpoint("svc"), gbus.endpoint("gcs")
        settings = Settings(PROBE, DetectorConfig(), 9.81, None, ImuConfig())
        self.cfg = ServiceConfig(settings=settings, gcs=(self.gcs.addr,), recordings=tmp,
                                 signing_key=key, identity=identity or IdentityConfig())  # fmt: skip
        links = Links(self.svc_probe, self.svc_gcs)
        self.loop = ServiceLoop(self.cfg, links, Recorder(tmp) if tmp else None, clock=self.clock)
        self.board_codec = MavCodec(1, COMPID_BOARD)
        self.gcs_codec = MavCodec(255, 190, key)
        self.gcs_unsigned = MavCodec(255, 190)

    def step(self, dt: float = 0.0, n: int = 1) -> None:
        for _ in range(n):
            self.clock.t += dt
            self.loop.step()

    def from_gcs(self, msg: Any, codec: MavCodec | None = None) -> None:
        self.gcs.send((codec or self.gcs_codec).encode(msg), self.svc_gcs.addr)

    def from_board(self, msg: Any) -> None:
        self.board.send(self.board_codec.encode(msg), self.svc_probe.addr)

    def drop(self, preset: str, seconds: float = 2.0, at_s: float = 0.6) -> None:
        """``seconds`` of board stream with a drop into ``preset`` at ``at_s``, stepped as it comes."""
        for d in board_datagrams(self.board_codec, seconds, ((preset, at_s),)):
            self.board.send(d, self.svc_probe.addr)
            self.step(0.0005)

    def step_until(self, done: Callable[[], bool], deadline: float) -> None:
        """Step (the worker runs on its own thread, in real time) until ``done()`` or the
        ``deadline`` (time.monotonic) passes."""
        while not done() and time.monotonic() < deadline:
            self.step(0.01)
            time.sleep(0.005)

    @staticmethod
    def received(ep: MemoryTransport, codec: MavCodec) -> list[Any]:
        out = []
        while (item := ep.recv(0.0)) is not None:
            out += codec.decode(item[0])
        return out

    def at_gcs(self, kind: str | None = None) -> list[Any]:
        msgs = self.received(self.gcs, self.gcs_codec)
        return [m for m in msgs if kind is None or m.get_type() == kind]

    @staticmethod
    def full_reports(msgs: list[Any]) -> list[Any]:
        """The full soil reports among ``msgs`` (each impact's preliminary one left out)."""
        return [m for m in msgs if m.get_type() == "SOILPROBE_SOIL_REPORT"
                and not m.flags & dialect.SOILPROBE_REPORT_FLAGS_PRELIMINARY]

    def collect_full(self, n: int, deadline: float) -> list[Any]:
        """Step until ``n`` full reports have reached the ground station (each comes after its
        preliminary one, once the field outputs are computed); every message received."""
        got: list[Any] = []
        while len(self.full_reports(got)) < n and time.monotonic() < deadline:
            self.step(0.01)
            got += self.at_gcs()
            time.sleep(0.005)
        return got

    def close(self) -> None:
        self.loop.shutdown(5.0)


@pytest.fixture
def rig() -> Any:
    r = Rig()
    yield r
    r.close()


def board_datagrams(codec: MavCodec, seconds: float, drops: tuple[tuple[str, float], ...],
                    seed: int = 0) -> list[bytes]:
    board = Board(PROBE, sensor=get_sensor("ideal_quiet"), seed=seed)  # PINNED (issue 10)
    todo = sorted(drops, key=lambda d: d[1])
    batcher = Batcher(board.rate_hz, board.lsb_mps2, t0_s=board.t0_s, system_id=1)
    out: list[bytes] = []
    t = 0.0
    while t < seconds:  # as the board sends: a few batches every 5 ms
        if todo and t >= todo[0][1] - 0.05 and not board.busy():  # one drop at a time
            preset, at = todo.pop(0)
            board.start_drop(preset, at_t_s=at)
        t = min(t + 0.005, seconds)
        _, counts, _ = board.samples_until(t)
        out += [codec.encode(batch_to_msg(codec, b)) for b in batcher.push(counts)]
    return out


def states(msgs: list[Any]) -> list[int]:
    return [int(m.system_status) for m in msgs if m.get_type() == "HEARTBEAT"]


def test_heartbeat_1hz_and_truthful_status(rig: Rig) -> None:
    rig.step(0.1, 25)  # 2.5 s without the probe
    hbs = [m for m in rig.at_gcs("HEARTBEAT")]
    assert len(hbs) == 3
    hb = hbs[0]
    assert (hb.type, hb.autopilot) == (dialect.MAV_TYPE_ONBOARD_CONTROLLER, dialect.MAV_AUTOPILOT_INVALID)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 191)
    assert set(states(hbs)) == {dialect.MAV_STATE_BOOT}
    rig.step(0.1, 10)
    rig.at_gcs()
    rig.step(0.1, 10)  # 4.5 s: the probe link has been silent > 3 s
    assert states(rig.at_gcs()) == [dialect.MAV_STATE_CRITICAL]
    rig.from_board(heartbeat_msg(rig.board_codec))
    rig.step(0.1, 10)
    assert states(rig.at_gcs()) == [dialect.MAV_STATE_STANDBY]
    for d in board_datagrams(rig.board_codec, 0.94, (("cohesive", 0.1),)):  # contact at 0.92 s
        rig.board.send(d, rig.svc_probe.addr)
    rig.step(0.0, 1)
    assert rig.loop.core.stream.collecting or rig.loop.worker.busy
    rig.step(1.0, 1)
    assert states(rig.at_gcs()) == [dialect.MAV_STATE_ACTIVE]


def test_link_figures_once_per_second(rig: Rig) -> None:
    for d in board_datagrams(rig.board_codec, 1.0, ()):
        rig.board.send(d, rig.svc_probe.addr)
    rig.step(0.0, 1)
    rig.step(1.0, 1)
    figs = {m.name: m.value for m in rig.at_gcs("NAMED_VALUE_INT")}
    assert set(figs) == {"SMP_RATE", "SMP_LOST", "FRM_DROP", "PROBE_ID", "PROBE_CAND"}
    assert figs["SMP_LOST"] == 0 and figs["FRM_DROP"] == 0 and figs["PROBE_CAND"] == 0
    assert figs["PROBE_ID"] == 1 * 256 + COMPID_BOARD  # learned: system 1, component 158
    assert figs["SMP_RATE"] > 15_000


def test_param_list_is_complete_and_indexed(rig: Rig) -> None:
    rig.from_gcs(rig.gcs_codec.mav.param_request_list_encode(1, 191))
    rig.step()
    pv = rig.at_gcs("PARAM_VALUE")
    assert [m.param_id for m in pv] == list(ALL_NAMES)
    assert [m.param_index for m in pv] == list(range(len(ALL_NAMES)))
    assert {m.param_count for m in pv} == {len(ALL_NAMES)}
    assert {m.param_type for m in pv} == {dialect.MAV_PARAM_TYPE_REAL32}
    assert dict((m.param_id, m.param_value) for m in pv)["PRB_MASS_KG"] == 8.0
    assert all(len(n) <= 16 for n in ALL_NAMES)
    # addressed to someone else: no answer; by name and by index: one answer each
    rig.from_gcs(rig.gcs_codec.mav.param_request_list_encode(1, 1))
    rig.from_gcs(rig.gcs_codec.mav.param_request_read_encode(1, 191, b"TRIG_G", -1))
    rig.from_gcs(rig.gcs_codec.mav.param_request_read_encode(0, 0, b"", 0))
    rig.step()
    got = rig.at_gcs("PARAM_VALUE")
    assert [(m.param_id, m.param_index) for m in got] == [("TRIG_G", 8), ("PRB_MASS_KG", 0)]


def test_param_set_valid_and_refused(rig: Rig) -> None:
    real32 = dialect.MAV_PARAM_TYPE_REAL32
    rig.from_gcs(rig.gcs_codec.mav.param_set_encode(1, 191, b"TRIG_G", 4.5, real32))
    rig.step()
    pv = rig.at_gcs("PARAM_VALUE")
    assert [(m.param_id, m.param_value) for m in pv] == [("TRIG_G", 4.5)]
    assert rig.loop.core.params.settings.detector.trigger_g == 4.5
    assert rig.loop.core.stream.detector.config.trigger_g == 4.5
    rig.step(1.0)  # the first heartbeat has gone; texts go out at once from now on
    rig.at_gcs()
    rig.from_gcs(rig.gcs_codec.mav.param_set_encode(1, 191, b"PRB_MASS_KG", -2.0, real32))
    rig.from_gcs(rig.gcs_codec.mav.param_set_encode(1, 191, b"PRB_CONE_DEG", 95.0, real32))
    rig.step()
    got = rig.at_gcs()
    pv = [(m.param_id, m.param_value) for m in got if m.get_type() == "PARAM_VALUE"]
    assert pv == [("PRB_MASS_KG", 8.0), ("PRB_CONE_DEG", 30.0)]
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert any("PRB_MASS_KG" in t and "refused" in t for t in texts)
    assert rig.loop.core.params.settings.probe == PROBE
    assert rig.loop.stats.param_refused == 2


def test_unknown_command_unsupported_and_request_message(rig: Rig) -> None:
    mav = rig.gcs_codec.mav
    rig.from_gcs(mav.command_long_encode(1, 191, 31000, 0, 0, 0, 0, 0, 0, 0, 0))
    rig.from_gcs(mav.command_long_encode(1, 191, dialect.MAV_CMD_REQUEST_MESSAGE, 0,
                                         dialect.MAVLINK_MSG_ID_SOILPROBE_SOIL_REPORT, 0, 0, 0, 0, 0, 0))
    rig.step()
    acks = [(m.command, m.result) for m in rig.at_gcs("COMMAND_ACK")]
    assert acks == [(31000, dialect.MAV_RESULT_UNSUPPORTED),
                    (dialect.MAV_CMD_REQUEST_MESSAGE, dialect.MAV_RESULT_FAILED)]  # no report yet


def test_forwarding_to_the_board_and_its_ack_back(rig: Rig) -> None:
    cmd = drop_preset_msg(rig.gcs_codec, 1, COMPID_BOARD, DropPreset(1))
    rig.from_gcs(cmd)
    rig.step()  # no board heard yet: nothing forwarded
    assert rig.received(rig.board, rig.board_codec) == []
    rig.from_board(heartbeat_msg(rig.board_codec))
    rig.step()
    rig.from_gcs(cmd)
    rig.step()
    at_board = [m for m in rig.received(rig.board, rig.board_codec) if m.get_type() == "COMMAND_LONG"]
    assert len(at_board) == 1
    fwd = at_board[0]
    assert (fwd.get_srcSystem(), fwd.get_srcComponent(), fwd.target_component) == (255, 190, COMPID_BOARD)
    rig.from_board(rig.board_codec.mav.command_ack_encode(fwd.command, dialect.MAV_RESULT_ACCEPTED,
                                                          0, 0, 255, 190))
    rig.step()
    acks = rig.at_gcs("COMMAND_ACK")
    assert [(a.get_srcComponent(), a.command, a.result) for a in acks] == [
        (COMPID_BOARD, dialect.MAV_CMD_SOILPROBE_DROP_PRESET, dialect.MAV_RESULT_ACCEPTED)]


def test_impact_report_recording_and_request_message(tmp_path: Path) -> None:
    rig = Rig(tmp_path / "rec")
    logger = logging.getLogger("onboard")
    old_level = logger.level
    logger.setLevel(logging.INFO)
    rig.loop.capture.attach()
    try:
        rig.drop("cohesive")
        deadline = time.monotonic() + 20
        got = rig.collect_full(1, deadline)
        reports = [msg_to_report(m) for m in got if m.get_type() == "SOILPROBE_SOIL_REPORT"]
        # a preliminary report once the class is known, then the full one
        assert [("preliminary" in r.flags) for r in reports] == [True, False]
        assert reports[0].impact_id == reports[1].impact_id and not reports[0].intervals
        report = reports[-1]
        assert report.soil_class.value == "cohesive" and report.intervals
        assert report.q_sbc_max_pa is not None and report.s_u_max_pa is not None  # field outputs
        assert reports[0].q_sbc_max_pa is None  # not in the preliminary report
        names = [m.name for m in got if m.get_type() == "NAMED_VALUE_INT"]
        assert names[:4] == ["IMPACT", "SOIL_CLS", "FLAGS", "MISSING"]
        assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("SOIL#1") for m in got)
        # the report goes out first; the model and the recording follow on the worker
        rig.step_until(lambda: rig.loop.stats.recordings > 0, deadline)
        rig.at_gcs()
        files = Recorder(tmp_path / "rec").list()
        assert len(files) == 1
        rec = read_recording(files[0])
        assert rec.report is not None and rec.report.impact_id == 1
        assert rec.report.profile is not None and rec.report.profile.size > 3
        assert rec.params["PRB_MASS_KG"] == 8.0 and rec.metadata["model_reading"] == "paper"
        assert rec.batches and any("impact 1 closed" in ln.message for ln in rec.log_lines)
        t, _ = rec.samples()
        assert t[0] <= report.t_contact_s - 0.05 and np.all(np.diff(t) > 0)
        # the last report on request
        rig.from_gcs(rig.gcs_codec.mav.command_long_encode(
            1, 191, dialect.MAV_CMD_REQUEST_MESSAGE, 1, dialect.MAVLINK_MSG_ID_SOILPROBE_SOIL_REPORT,
            0, 0, 0, 0, 0, 0))  # fmt: skip
        rig.step()
        again = rig.at_gcs()
        assert [m.result for m in again if m.get_type() == "COMMAND_ACK"] == [dialect.MAV_RESULT_ACCEPTED]
        resent = [m for m in again if m.get_type() == "SOILPROBE_SOIL_REPORT"]
        assert len(resent) == 1 and msg_to_report(resent[0]) == report
        # with the depth profile it announces (a ground station waits for those frames)
        frames = [m for m in again if m.get_type() == "SOILPROBE_DEPTH_PROFILE"]
        assert len(frames) == resent[0].profile_chunks > 0
        assert [m.chunk_index for m in frames] == list(range(len(frames)))
    finally:
        rig.loop.capture.detach()
        logger.setLevel(old_level)
        rig.close()


def test_recording_failure_keeps_reporting_and_goes_critical(tmp_path: Path) -> None:
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the recordings folder should be")
    rig = Rig(blocker / "rec")
    try:
        rig.step(1.0)
        rig.drop("frictional")
        rig.step_until(lambda: rig.loop.stats.recording_failures > 0, time.monotonic() + 20)
        got = rig.collect_full(1, time.monotonic() + 20)  # the report is not held back by it
        assert len(Rig.full_reports(got)) == 1
        assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("recording failed")
                   for m in got)  # fmt: skip
        assert rig.loop.stats.recording_failures == 1
        rig.step(1.0)
        assert states(rig.at_gcs()) == [dialect.MAV_STATE_CRITICAL]
    finally:
        rig.close()


def test_signing_refuses_unsigned_param_set_and_commands() -> None:
    rig = Rig(key=KEY)
    try:
        real32 = dialect.MAV_PARAM_TYPE_REAL32
        rig.step(1.0)
        rig.from_gcs(rig.gcs_unsigned.mav.param_set_encode(1, 191, b"TRIG_G", 5.0, real32),
                     rig.gcs_unsigned)  # fmt: skip
        rig.from_gcs(rig.gcs_unsigned.mav.command_long_encode(1, 191, 31000, 0, 0, 0, 0, 0, 0, 0, 0),
                     rig.gcs_unsigned)  # fmt: skip
        rig.from_gcs(rig.gcs_unsigned.mav.param_request_list_encode(1, 191), rig.gcs_unsigned)
        rig.step()
        got = rig.at_gcs()
        kinds = [m.get_type() for m in got]
        assert "COMMAND_ACK" not in kinds
        assert kinds.count("PARAM_VALUE") == len(ALL_NAMES)  # reading is allowed unsigned
        texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
        assert texts == ["refused 1 unsigned or badly signed frames"]  # then rate-limited
        assert rig.loop.core.params.settings.detector.trigger_g == 3.0
        assert rig.loop.stats.refused_unsigned == 2
        rig.from_gcs(rig.gcs_codec.mav.param_set_encode(1, 191, b"TRIG_G", 5.0, real32))
        rig.step()
        assert [(m.param_id, m.param_value) for m in rig.at_gcs("PARAM_VALUE")] == [("TRIG_G", 5.0)]
        assert all(m._signed for m in got)  # noqa: SLF001 - everything we send is signed
    finally:
        rig.close()


def imu_msgs(codec: MavCodec, n: int, t0_us: int = 2_000_000, period_us: int = 1000) -> list[Any]:
    """``n`` HIGHRES_IMU of IMU 0 hanging at rest (zacc = -g, FRD)."""
    return [codec.mav.highres_imu_encode(t0_us + i * period_us, 0.0, 0.0, -9.81, 0, 0, 0, 0, 0, 0, 0,
                                         0, 0, 20, 0b111, 0) for i in range(n)]  # fmt: skip


def test_highres_imu_source_locks_in_when_its_sender_is_configured() -> None:
    rig = Rig(identity=IdentityConfig(1, COMPID_BOARD))
    try:
        for msg in imu_msgs(rig.board_codec, 1000):  # 1 s at 1 kHz
            rig.from_board(msg)
        rig.step(0.0, 3)
        for d in board_datagrams(rig.board_codec, 0.05, ()):
            rig.board.send(d, rig.svc_probe.addr)
        rig.step(0.1, 2)
        st = rig.loop.current_stats()
        assert rig.loop.core.stream.source == "highres_imu"
        assert st.highres_imu == 1000 and st.samples >= 900  # the last partial batch is still open
        assert st.samples_lost == 0 and st.dropped_by_reason.get("not_highres_imu", 0) > 0
        t = rig.loop.core.stream.ring[-1]
        assert abs(float(t.accel_mps2.mean()) - 9.81) < 0.01  # sign -1 on z: +g at rest
    finally:
        rig.close()


def test_highres_imu_is_no_sample_source_when_not_configured(rig: Rig) -> None:
    for msg in imu_msgs(rig.board_codec, 500):
        rig.from_board(msg)
    rig.step(0.0, 2)
    st = rig.loop.current_stats()
    assert (st.highres_imu, st.highres_imu_ignored, st.samples) == (500, 500, 0)
    assert rig.loop.core.stream.source is None and st.probe is None and st.frames_dropped == 0


def test_one_socket_mode() -> None:
    clock = FakeClock()
    bus = MemoryBus()
    svc, board, gcs = bus.endpoint("svc"), bus.endpoint("board"), bus.endpoint("gcs")
    settings = Settings(PROBE, DetectorConfig(), 9.81, None, ImuConfig())
    cfg = ServiceConfig(settings=settings, gcs=(), recordings=None, probe_bind=("x", 1), gcs_bind=("x", 1))
    assert cfg.shared_socket
    pc, gc = make_codecs(1, 191, None, False, True)
    assert pc is gc
    loop = ServiceLoop(cfg, Links(svc, None), None, clock=clock)
    assert loop.core.probe_codec is loop.core.gcs_codec
    try:
        bcodec, gcodec = MavCodec(1, COMPID_BOARD), MavCodec(255, 190)
        for d in board_datagrams(bcodec, 0.2, ()):
            board.send(d, svc.addr)
        gcs.send(gcodec.encode(gcodec.mav.param_request_list_encode(1, 191)), svc.addr)
        for _ in range(3):
            clock.t += 0.5
            loop.step()
        got = Rig.received(gcs, gcodec)
        assert [m.get_type() for m in got].count("PARAM_VALUE") == len(ALL_NAMES)
        assert "HEARTBEAT" in [m.get_type() for m in got]  # to every peer seen
        assert loop.current_stats().samples > 3000
    finally:
        loop.shutdown(5.0)


def test_autopilot_imu_and_a_stray_frame_first_then_every_board_drop_is_reported() -> None:
    """On a shared network: the autopilot (system 1, component 1) streams HIGHRES_IMU at 50 Hz and
    system 77 sends one valid HIGHRES_IMU and one valid batch, all before the board starts."""
    rig = Rig()
    autopilot, stray = MavCodec(1, 1), MavCodec(77, COMPID_BOARD)
    try:
        for i, msg in enumerate(imu_msgs(autopilot, 50, period_us=20_000)):  # 1 s at 50 Hz
            rig.board.send(autopilot.encode(msg), rig.svc_probe.addr)
            rig.step(0.02)
            if i == 25:
                rig.board.send(stray.encode(imu_msgs(stray, 1)[0]), rig.svc_probe.addr)
                rig.board.send(board_datagrams(stray, 0.01, ())[0], rig.svc_probe.addr)
        assert rig.loop.current_stats().probe is None
        frames = board_datagrams(rig.board_codec, 5.0, (("cohesive", 0.6), ("frictional", 3.0)))
        ap = imu_msgs(autopilot, len(frames) // 10 + 1, t0_us=30_000_000, period_us=20_000)
        for k, d in enumerate(frames):
            rig.board.send(d, rig.svc_probe.addr)
            if k % 10 == 0:  # about 50 Hz beside the board's 174 batches a second
                rig.board.send(autopilot.encode(ap[k // 10]), rig.svc_probe.addr)
            rig.step(0.0005)
        got = rig.collect_full(2, time.monotonic() + 30)
        st = rig.loop.current_stats()
        reports = [msg_to_report(m).soil_class.value for m in Rig.full_reports(got)]
        assert reports == ["cohesive", "frictional"]
        assert st.probe == (1, COMPID_BOARD) and st.impacts == st.reports_sent == 2
        assert st.samples == len(frames) * 115 and st.samples_lost == 0
        assert st.dropped_by_reason == {"unconfirmed": 1}  # the stray batch
    finally:
        rig.close()
