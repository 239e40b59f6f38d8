"""Ground station loop on a MemoryBus with a fake clock: commands, retries, heartbeats, stop rules.

``FakeService`` stands in for the onboard service (compid 191) and the board behind it (158); the
CLI tests reuse it over real UDP sockets.
"""

from __future__ import annotations

import itertools
import threading
from typing import Any

import pytest
from test_groundstation_station import report

from groundstation import commands as gc
from groundstation.__main__ import exit_code
from groundstation.loop import CommandDone, GroundLoop, LoopConfig, StatusDue, TargetChosen
from groundstation.station import AckReceived, Station
from onboard.link import control
from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.link.transport import Addr, MemoryBus, Transport

REAL32, INT32 = dialect.MAV_PARAM_TYPE_REAL32, dialect.MAV_PARAM_TYPE_INT32


class FakeService:
    """Answers like the onboard service: PARAM_* for its parameters (refusing the names in
    ``refuse`` by echoing the old value plus a STATUSTEXT), and ACKs a forwarded drop as the board
    (compid 158), ignoring the first ``ignore_drops`` tries. ``skip_seq`` frames are skipped in the
    header seq after every frame sent (simulated loss). ``lose_index`` is left out of the first
    answer to PARAM_REQUEST_LIST."""

    def __init__(
        self, transport: Transport, system_id: int, *, refuse: tuple[str, ...] = (),
        ignore_drops: int = 0, skip_seq: int = 0, lose_index: int | None = None,
    ) -> None:  # fmt: skip
        self.transport = transport
        self.codec = MavCodec(system_id, control.COMPID_SERVICE)
        self.board = MavCodec(system_id, control.COMPID_BOARD)
        self.params: dict[str, tuple[float, int]] = {
            "DET_THRESH_G": (3.0, REAL32), "FIT_ITER": (50.0, INT32), "RATE_HZ": (10000.0, REAL32),
        }  # fmt: skip
        self.refuse, self.ignore_drops, self.skip_seq = refuse, ignore_drops, skip_seq
        self.lose_index = lose_index
        self.drops: list[control.DropPreset] = []
        self.gcs_heartbeats = 0
        self.gcs: Addr | None = None
        self.lock = threading.Lock()

    def send(self, msg: Any, codec: MavCodec | None = None) -> None:
        codec = codec or self.codec
        with self.lock:
            data = codec.encode(msg)
            codec.mav.seq = (codec.mav.seq + self.skip_seq) % 256
        self.transport.send(data, self.gcs)

    def heartbeat(self) -> None:
        self.send(control.heartbeat_msg(self.codec))

    def report(self, impact_id: int) -> None:
        for m in lm.report_to_msgs(
            self.codec, report(impact_id=impact_id, t_contact_s=float(impact_id))
        ):
            self.send(m)

    def figures(self, rate: int = 10000, lost: int = 0, dropped: int = 0) -> None:
        for name, value in (("SMP_RATE", rate), ("SMP_LOST", lost), ("FRM_DROP", dropped)):
            self.send(self.codec.mav.named_value_int_encode(0, name.encode(), value))

    def _value(self, name: str) -> None:
        value, ptype = self.params[name]
        index = list(self.params).index(name)
        self.send(
            self.codec.mav.param_value_encode(name.encode(), value, ptype, len(self.params), index)
        )

    def serve(self, timeout_s: float = 0.0) -> bool:
        """Handle one datagram from the ground station; False if none came."""
        got = self.transport.recv(timeout_s)
        if got is None:
            return False
        data, addr = got
        for msg in self.codec.decode(data):
            self.handle(msg, addr)
        return True

    def handle(self, msg: Any, addr: Addr) -> None:
        kind, me = msg.get_type(), self.codec.system_id
        if kind == "HEARTBEAT":
            self.gcs, self.gcs_heartbeats = addr, self.gcs_heartbeats + 1
        elif kind == "PARAM_REQUEST_LIST" and control.is_for_me(msg, me, control.COMPID_SERVICE):
            for i, name in enumerate(self.params):
                if i != self.lose_index:
                    self._value(name)
            self.lose_index = None
        elif kind == "PARAM_REQUEST_READ" and control.is_for_me(msg, me, control.COMPID_SERVICE):
            names = list(self.params)
            name = msg.param_id if msg.param_index < 0 else names[msg.param_index]
            if name in self.params:  # unknown names get no answer (MAVLink parameter protocol)
                self._value(name)
        elif kind == "PARAM_SET" and control.is_for_me(msg, me, control.COMPID_SERVICE):
            name = msg.param_id
            if name not in self.params:
                return
            if name in self.refuse:
                for m in lm.statustext_msgs(
                    self.codec, f"{name}: refused", dialect.MAV_SEVERITY_WARNING
                ):
                    self.send(m)
            else:
                self.params[name] = (float(msg.param_value), self.params[name][1])
            self._value(name)
        elif kind == "COMMAND_LONG" and control.is_for_me(msg, me, control.COMPID_BOARD):
            cmd = control.read_drop_preset(msg)
            if cmd is None:
                return
            self.drops.append(cmd)
            if len(self.drops) > self.ignore_drops:
                self.send(
                    control.command_ack_msg(self.board, msg, dialect.MAV_RESULT_ACCEPTED),
                    self.board,
                )


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _setup(config: LoopConfig, factories: list[gc.CommandFactory] | None = None, **svc_kw: Any):  # type: ignore[no-untyped-def]
    bus = MemoryBus()
    gcs_ep, svc_ep = bus.endpoint("gcs"), bus.endpoint("svc")
    clock, events = FakeClock(), []
    codec = MavCodec(255, 190)
    loop = GroundLoop(gcs_ep, codec, Station(255), config, factories or [], events.append, clock)
    svc = FakeService(svc_ep, 1, **svc_kw)
    return loop, svc, clock, events, codec


def _run(loop: GroundLoop, svc: FakeService, clock: FakeClock, step_s: float = 0.05,
         max_steps: int = 2000, on_step: Any = None) -> None:  # fmt: skip
    for _ in range(max_steps):
        if loop.finished(clock()):
            return
        loop.poll(0.0)
        while loop.transport.pending():  # type: ignore[attr-defined]
            loop.poll(0.0)
        while svc.serve():
            pass
        if on_step is not None:
            on_step()
        clock.t += step_s
    raise AssertionError("loop did not finish")


def test_commands_in_order_with_refusal_lost_param_and_drop_retry() -> None:
    def factories(codec: MavCodec) -> list[gc.CommandFactory]:
        return [
            lambda t, s: gc.ParamSet(
                codec, t, "DET_THRESH_G", 2.5, s.params_of(t).get("DET_THRESH_G")
            ),
            lambda t, s: gc.ParamSet(codec, t, "FIT_ITER", 80, s.params_of(t).get("FIT_ITER")),
            lambda t, s: gc.ParamSet(codec, t, "NO_SUCH", 1.0),
            lambda t, s: gc.ParamList(codec, t),
            lambda t, s: gc.Drop(codec, t, "clay", v0_mps=8.0),
        ]

    bus = MemoryBus()
    gcs_ep, svc_ep = bus.endpoint("gcs"), bus.endpoint("svc")
    clock, events = FakeClock(), []
    codec = MavCodec(255, 190)
    loop = GroundLoop(gcs_ep, codec, Station(255), LoopConfig(count=1, timeout_s=60),
                      factories(codec), events.append, clock)  # fmt: skip
    svc = FakeService(svc_ep, 1, refuse=("FIT_ITER",), ignore_drops=1, lose_index=2)
    svc.heartbeat()
    start = clock.t
    state = {"reported": False}

    def board_drops() -> None:  # the board streams an impact once it accepted the drop
        if len(svc.drops) > svc.ignore_drops and not state["reported"]:
            state["reported"] = True
            svc.report(1)

    _run(loop, svc, clock, on_step=board_drops)
    result = loop.result()
    assert result.reports == 1 and not result.timed_out and result.commands_not_run == 0
    set_good, set_bad, set_unknown, listing, drop = result.results
    assert isinstance(set_good, gc.ParamSetResult) and set_good.in_force == 2.5
    assert isinstance(set_bad, gc.ParamSetResult) and set_bad.in_force == 50.0
    assert set_bad.param_type == INT32 and svc.params["FIT_ITER"] == (50.0, INT32)
    assert isinstance(set_unknown, gc.ParamSetResult) and set_unknown.in_force is None
    assert isinstance(listing, gc.ParamListResult) and listing.complete
    assert [p.name for p in listing.params] == ["DET_THRESH_G", "FIT_ITER", "RATE_HZ"]
    assert listing.params[0].value == 2.5
    assert isinstance(drop, gc.DropResult) and drop.accepted and drop.preset_index == 1
    assert [d.confirmation for d in svc.drops] == [0, 1] and svc.drops[0].v0_mps == 8.0
    assert exit_code(result, 1) == 4  # the refusal decides
    assert [e for e in events if isinstance(e, TargetChosen)] == [TargetChosen(1, ("svc", 2))]
    assert sum(isinstance(e, CommandDone) for e in events) == 5
    # GCS heartbeat about 1 Hz of (fake) time.
    elapsed = clock.t - start
    assert abs(svc.gcs_heartbeats - (elapsed + 1)) <= 1.5
    # The unknown name took 4 reads 1 s apart; the drop's retry came 1 s after its first try.
    assert elapsed > 5.0


def test_count_reached_ends_the_run_without_commands() -> None:
    loop, svc, clock, events, _ = _setup(LoopConfig(count=2, status_interval_s=0.5))
    svc.heartbeat()
    ids = itertools.count(1)
    _run(loop, svc, clock, on_step=lambda: svc.report(next(ids)) if clock.t > 101 else None)
    assert loop.result().reports == 2 and exit_code(loop.result(), 2) == 0
    statuses = [e for e in events if isinstance(e, StatusDue)]
    assert statuses and statuses[-1].statuses[0].system_id == 1


def test_timeout_without_payload() -> None:
    loop, svc, clock, _, _ = _setup(
        LoopConfig(count=2, timeout_s=3.0), [lambda t, s: gc.Drop(loop.codec, t, "mixed")]
    )
    _run(loop, svc, clock)
    result = loop.result()
    assert result.timed_out and result.reports == 0 and result.commands_not_run == 1
    assert result.target_system is None
    assert clock.t - 100.0 == pytest.approx(3.0, abs=0.06)
    assert exit_code(result, 2) == 3 and exit_code(result, None) == 5


def test_timeout_without_count_is_success() -> None:
    loop, svc, clock, _, _ = _setup(LoopConfig(timeout_s=2.0))
    svc.heartbeat()
    svc.report(1)
    _run(loop, svc, clock)
    result = loop.result()
    assert result.timed_out and result.reports == 1 and exit_code(result, None) == 0


def test_drop_without_ack_gives_up_after_four_tries() -> None:
    loop, svc, clock, _, _ = _setup(LoopConfig(), [lambda t, s: gc.Drop(loop.codec, t, "gravel")],
                                    ignore_drops=99)  # fmt: skip
    svc.heartbeat()
    _run(loop, svc, clock)
    (drop,) = loop.result().results
    assert isinstance(drop, gc.DropResult) and drop.result is None and drop.preset_index == 3
    assert [d.confirmation for d in svc.drops] == [0, 1, 2, 3]
    assert exit_code(loop.result(), None) == 5


def test_preset_names_follow_the_board_order() -> None:
    from sim_sitl.board import PRESET_ORDER

    assert gc.DROP_PRESETS == PRESET_ORDER
    assert gc.preset_index("gravel") == PRESET_ORDER.index("gravel_medium")
    assert gc.preset_index("4") == 4


def test_drop_in_progress_stops_retries_then_waits_for_the_final_ack() -> None:
    codec = MavCodec(255, 190)

    def ack(result: int) -> AckReceived:
        return AckReceived(1, 158, control.CMD_DROP_PRESET, result, 255, 190)

    drop = gc.Drop(codec, 1, "mixed", in_progress_s=5.0)
    assert len(drop.tick(0.0)) == 1
    drop.on_event(ack(dialect.MAV_RESULT_IN_PROGRESS), 0.5)
    assert [drop.tick(t) for t in (1.0, 2.0, 3.0, 4.0)] == [[], [], [], []] and not drop.done
    drop.on_event(AckReceived(2, 158, control.CMD_DROP_PRESET, 0, 255, 190), 4.5)  # other system
    drop.on_event(ack(dialect.MAV_RESULT_ACCEPTED), 4.6)
    assert drop.result is not None and drop.result.accepted
    stuck = gc.Drop(codec, 1, "mixed", in_progress_s=5.0)
    stuck.tick(0.0)
    stuck.on_event(ack(dialect.MAV_RESULT_IN_PROGRESS), 0.1)
    stuck.tick(5.2)
    assert stuck.result is not None and stuck.result.result == dialect.MAV_RESULT_IN_PROGRESS
    assert not stuck.result.accepted
