"""Missions over a bad radio (issue 12): uploads through 30 % packet loss each way.

- In process, on injected time: the real :class:`MissionServer` and the real
  :class:`MissionUpload`, every message packed by one side and parsed by the other, each send one
  datagram through a seeded :class:`LossDecider`, both ``poll``s stepped on a simulated clock.
  Deterministic (the same seed, the same run) and fast.
- Through sockets: a real ``ppf autopilot`` process, a :class:`LossyRelay` and ``GcsClient``.
"""

from __future__ import annotations

import itertools
import random
from collections.abc import Sequence
from dataclasses import dataclass, field

from fullstack import running_stack

from ppf.autopilot.mission_server import ACK_REPEATS, PROTOCOL_TIMEOUT_S, REQUEST_INTERVAL_S, MissionServer
from ppf.gcs.transfer import MissionUpload
from ppf.missions.examples import random_mission
from ppf.missions.geo import DEFAULT_HOME
from ppf.missions.model import MissionItem, mission_path
from ppf.protocol.dialect import mavlink, parser
from ppf.protocol.ids import GCS, VEHICLE
from ppf.protocol.missions import item_message
from ppf.stack.client import GcsClient
from ppf.transport import Direction, LossDecider, LossyRelay, free_udp_port

LOSS = 0.3  # each way
STEP_S = 0.01  # the simulated clock's step, and each datagram's time in the air
UP, DOWN = Direction.UP, Direction.DOWN


@dataclass
class Air:
    """The radio between a GCS (255, 190) and a vehicle (1, 1), on a simulated clock: a send is one
    datagram (as ``Link.send``), kept or lost by ``decider``, delivered ``STEP_S`` later, in order."""

    decider: LossDecider
    packers: dict[Direction, mavlink.MAVLink] = field(
        default_factory=lambda: {UP: parser(*GCS), DOWN: parser(*VEHICLE)}
    )
    readers: dict[Direction, mavlink.MAVLink] = field(default_factory=lambda: {UP: parser(), DOWN: parser()})
    flying: list[tuple[float, Direction, bytes]] = field(default_factory=list)
    last_delivered_s: dict[Direction, float] = field(default_factory=dict)
    sent: list[tuple[float, Direction, object]] = field(default_factory=list)  # every message, lost or not

    def send(self, direction: Direction, msgs: Sequence, now_s: float) -> None:
        if not msgs:
            return
        mav = self.packers[direction]
        frames = []
        for m in msgs:
            frames.append(bytes(m.pack(mav)))
            mav.seq = (mav.seq + 1) % 256
            self.sent.append((now_s, direction, m))
        if self.decider.passes(direction):
            self.flying.append((now_s + STEP_S, direction, b"".join(frames)))

    def deliver(self, now_s: float, direction: Direction) -> list:
        due = [f for f in self.flying if f[0] <= now_s + 1e-9 and f[1] is direction]
        self.flying = [f for f in self.flying if f not in due]
        out = []
        for _, _, data in due:
            out += self.readers[direction].parse_buffer(data) or []
            self.last_delivered_s[direction] = now_s
        return out


@dataclass
class Clock:
    t_s: float = 0.0
    steps: int = 0

    def tick(self) -> None:
        self.steps += 1
        self.t_s = self.steps * STEP_S


def step(air: Air, clock: Clock, server: MissionServer, up: MissionUpload | None) -> None:
    """One step of both ends: deliveries, answers (each answer one datagram, as the autopilot
    sends per frame), then both ``poll``s. ``up`` None: the GCS has gone (it hears and says nothing)."""
    t = clock.t_s
    for msg in air.deliver(t, UP):
        air.send(DOWN, server.handle(msg, t), t)
    air.send(DOWN, server.poll(t), t)
    to_gcs = air.deliver(t, DOWN)
    if up is not None:
        for msg in to_gcs:
            air.send(UP, up.handle(msg, t), t)
        air.send(UP, up.poll(t), t)
    clock.tick()


def upload(air: Air, clock: Clock, server: MissionServer, items: list[MissionItem]) -> MissionUpload:
    up = MissionUpload(items, VEHICLE)
    air.send(UP, up.start(clock.t_s), clock.t_s)
    while not up.done:
        step(air, clock, server, up)
    return up


def campaign(seed: int, runs: int, count: int) -> tuple[list[float], int]:
    """``runs`` uploads of ``count``-item missions back to back through 30 % loss each way;
    each must be accepted and stored exactly. Returns the uploads' times and the datagrams lost."""
    rng = random.Random(seed)
    air, clock, server = Air(LossDecider(random.Random(seed + 1), LOSS, LOSS)), Clock(), MissionServer()
    durations = []
    for run in range(runs):
        items = random_mission(count, rng)
        t0 = clock.t_s
        up = upload(air, clock, server, items)
        durations.append(clock.t_s - t0)
        assert up.error is None, f"upload {run} of {count} items failed at {clock.t_s:.2f} s: {up.error}"
        assert server.items == items, f"upload {run}: the stored mission is not the one uploaded"
        assert server.upload is None
    return durations, sum(air.decider.dropped.values())


def test_fifty_20_item_uploads_through_30_percent_loss_all_arrive_exactly():
    durations, dropped = campaign(seed=12, runs=50, count=20)
    assert dropped > 300  # the loss was real: about a third of some 1700 datagrams
    # About 0.26 s of re-requests per item at 30 % each way, plus the final ACK's fate.
    assert max(durations) < 20.0 and sum(durations) / len(durations) < 10.0


def test_ten_200_item_uploads_through_30_percent_loss_all_arrive_exactly():
    mission = random_mission(200, random.Random(0))
    path, _ = mission_path(mission, DEFAULT_HOME)
    assert len(path.segments) == 200  # a long mission the vehicle can fly, not just store
    durations, _ = campaign(seed=200, runs=10, count=200)
    assert max(durations) < 120.0  # each finishes, however many requests were lost on the way


def _scripted() -> tuple[MissionServer, mavlink.MAVLink, mavlink.MAVLink, mavlink.MAVLink]:
    """A server and three packers: GCS (255, 190), another GCS (255, 200) and a reader."""
    return MissionServer(), parser(*GCS), parser(255, 200), parser()


def _to_vehicle(reader: mavlink.MAVLink, sender: mavlink.MAVLink, msg):
    return reader.parse_buffer(bytes(msg.pack(sender)))[0]


def test_the_gcs_vanishing_mid_upload_is_cancelled_after_5_s_and_the_old_mission_kept():
    rng = random.Random(7)
    air, clock, server = Air(LossDecider(random.Random(8), LOSS, LOSS)), Clock(), MissionServer()
    old = random_mission(20, rng)
    assert upload(air, clock, server, old).error is None
    new = random_mission(200, rng)
    up = MissionUpload(new, VEHICLE)
    air.send(UP, up.start(clock.t_s), clock.t_s)
    while server.upload is None or len(server.upload.items) < 50:  # until 50 items are in
        step(air, clock, server, up)
    vanished_s, notes_before = clock.t_s, len(server.notes)
    air.sent.clear()
    cancel_s = None
    while cancel_s is None:
        step(air, clock, server, None)  # the GCS is gone: it neither hears nor speaks
        acks = [(t, m) for t, d, m in air.sent if d is DOWN and m.get_type() == "MISSION_ACK"]
        if acks:
            cancel_s, ack = acks[0]
        assert clock.t_s - vanished_s < 3 * PROTOCOL_TIMEOUT_S, "the vehicle never gave up"
    assert ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    heard_s = air.last_delivered_s[UP]  # the GCS's last datagram that arrived
    assert PROTOCOL_TIMEOUT_S <= cancel_s - heard_s < PROTOCOL_TIMEOUT_S + 2 * STEP_S
    requests = [t for t, d, m in air.sent if d is DOWN and m.get_type() == "MISSION_REQUEST_INT"]
    # Asked again every 250 ms while it waited (a request just before vanishing may count too).
    gaps = [b - a for a, b in itertools.pairwise(requests)]
    assert len(requests) >= PROTOCOL_TIMEOUT_S / REQUEST_INTERVAL_S - 2
    assert all(abs(g - REQUEST_INTERVAL_S) < 2 * STEP_S for g in gaps)
    assert server.items == old and server.upload is None
    said = [text for _, text in server.notes[notes_before:]]
    assert len(said) == 1 and said[0].startswith("mission upload cancelled: nothing from the GCS for 5 s")
    # Silence afterwards, and the next upload goes through.
    for _ in range(200):
        step(air, clock, server, None)
    assert not [m for t, d, m in air.sent if d is DOWN and t > cancel_s]
    assert upload(air, clock, server, new).error is None and server.items == new


def test_a_repeated_count_asks_again_and_a_new_count_starts_over_without_mixing():
    server, gcs, other, reader = _scripted()
    a, b = random_mission(3, random.Random(1)), random_mission(3, random.Random(2))

    def send(msg, t: float, sender: mavlink.MAVLink = gcs) -> list:
        return server.handle(_to_vehicle(reader, sender, msg), t)

    count = mavlink.MAVLink_mission_count_message(*VEHICLE, 3, 0)
    assert [m.seq for m in send(count, 0.0)] == [0]
    # Our request lost: the GCS sends its count again at 1.5 s, and again at 4.5 s. The same
    # transfer goes on (no restart) and the protocol timeout counts from the last count.
    transfer = server.upload
    assert [m.seq for m in send(count, 1.5)] == [0] and server.upload is transfer
    assert [m.seq for m in send(count, 4.5)] == [0] and server.upload is transfer
    assert all(m.get_type() == "MISSION_REQUEST_INT" for m in server.poll(9.0))  # 4.5 s after: alive
    # Another GCS is refused meanwhile, and its items are not taken.
    assert send(count, 5.0, other)[0].type == mavlink.MAV_MISSION_DENIED
    assert send(item_message(VEHICLE, 0, b[0]), 5.0, other) == []
    # Two items of mission a, then the same count again: a new upload (b) from item 0.
    assert [m.seq for m in send(item_message(VEHICLE, 0, a[0]), 6.0)] == [1]
    assert [m.seq for m in send(item_message(VEHICLE, 1, a[1]), 6.1)] == [2]
    assert [m.seq for m in send(count, 6.2)] == [0] and server.upload is not transfer
    for seq in range(3):
        out = send(item_message(VEHICLE, seq, b[seq]), 6.3 + 0.1 * seq)
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert server.items == b  # all of b, nothing of a
    # The ACK lost: the last item again gets it again; any other item is ignored.
    assert send(item_message(VEHICLE, 2, b[2]), 8.0)[0].type == mavlink.MAV_MISSION_ACCEPTED
    assert send(item_message(VEHICLE, 1, b[1]), 8.1) == []


def test_a_lost_refusal_is_said_again_not_taken_for_the_previous_acceptance():
    server, gcs, _, reader = _scripted()
    good = random_mission(4, random.Random(3))

    def send(msg, t: float) -> list:
        return server.handle(_to_vehicle(reader, gcs, msg), t)

    send(mavlink.MAVLink_mission_count_message(*VEHICLE, 4, 0), 0.0)
    for seq in range(4):
        out = send(item_message(VEHICLE, seq, good[seq]), 0.1 * seq)
    assert out[0].type == mavlink.MAV_MISSION_ACCEPTED
    # A second upload whose item 3 (the seq that ended the first) is refused; that ACK is lost.
    bad = [*good[:3], MissionItem(177, 0.0, 0.0, 0.0, param1=1.0)]  # DO_JUMP: unsupported
    send(mavlink.MAVLink_mission_count_message(*VEHICLE, 4, 0), 1.0)
    for seq in range(4):
        out = send(item_message(VEHICLE, seq, bad[seq]), 1.1 + 0.1 * seq)
    assert out[0].type == mavlink.MAV_MISSION_UNSUPPORTED
    again = send(item_message(VEHICLE, 3, bad[3]), 3.0)
    assert again[0].type == mavlink.MAV_MISSION_UNSUPPORTED and server.items == good


def test_after_a_lossy_upload_the_acceptance_is_repeated_until_the_gcs_moves_on():
    server, gcs, _, reader = _scripted()
    items = random_mission(2, random.Random(4))

    def send(msg, t: float) -> list:
        return server.handle(_to_vehicle(reader, gcs, msg), t)

    def acks(t: float) -> list[int]:
        return [m.type for m in server.poll(t) if m.get_type() == "MISSION_ACK"]

    # A clean upload: one ACK, no repeats (a loss-free link sees no extra frame).
    send(mavlink.MAVLink_mission_count_message(*VEHICLE, 2, 0), 0.0)
    send(item_message(VEHICLE, 0, items[0]), 0.1)
    send(item_message(VEHICLE, 1, items[1]), 0.2)
    assert [acks(0.2 + REQUEST_INTERVAL_S * k) for k in range(1, 4)] == [[], [], []]
    # A lossy one (item 1 had to be asked for again): ACCEPTED twice more, 250 ms apart.
    send(mavlink.MAVLink_mission_count_message(*VEHICLE, 2, 0), 1.0)
    send(item_message(VEHICLE, 0, items[0]), 1.1)
    assert server.poll(1.1 + REQUEST_INTERVAL_S)[0].seq == 1  # its item lost: asked again
    send(item_message(VEHICLE, 1, items[1]), 1.5)
    repeats = [acks(1.5 + REQUEST_INTERVAL_S * k) for k in range(1, ACK_REPEATS + 3)]
    assert repeats == [[mavlink.MAV_MISSION_ACCEPTED]] * ACK_REPEATS + [[]] * 2
    # Repeats stop as soon as the GCS says anything else of the mission protocol.
    send(item_message(VEHICLE, 1, items[1]), 3.0)  # it missed them all: said again, repeats again
    send(mavlink.MAVLink_mission_request_list_message(*VEHICLE, 0), 3.1)  # then it moves on
    assert acks(3.0 + REQUEST_INTERVAL_S) == []


def test_the_gcs_ignores_an_acceptance_before_it_has_sent_its_last_item():
    up = MissionUpload(random_mission(3, random.Random(5)), VEHICLE)
    reader, vehicle = parser(), parser(*VEHICLE)

    def heard(msg):
        return reader.parse_buffer(bytes(msg.pack(vehicle)))[0]

    up.start(0.0)
    accepted = mavlink.MAVLink_mission_ack_message(*GCS, mavlink.MAV_MISSION_ACCEPTED, 0)
    assert up.handle(heard(accepted), 0.1) == [] and not up.done  # the previous upload's repeat
    for seq in range(3):
        assert up.handle(heard(mavlink.MAVLink_mission_request_int_message(*GCS, seq, 0)), 0.2)
    up.handle(heard(accepted), 0.3)
    assert up.done and up.error is None


def test_uploads_through_a_lossy_relay_to_a_real_autopilot(tmp_path):
    """A real ``ppf autopilot`` (no SITL: missions need none), its GCS link through a seeded
    relay losing 30 % each way, ppf's own ground station uploading twice; then a loss-free
    download reads back the last mission exactly."""
    rng = random.Random(2024)
    gcs_port = free_udp_port()
    decider = LossDecider(random.Random(2025), LOSS, LOSS)
    with (
        LossyRelay(decider, ("127.0.0.1", gcs_port)) as relay,
        running_stack(tmp_path, start=False, gcs_port=relay.port) as stack,
    ):
        stack.start("autopilot", stack.autopilot_command())
        with GcsClient(f"udpin:127.0.0.1:{gcs_port}", alive=stack.check) as gcs:
            gcs.connect()
            # 20-item uploads (~7 s each at this loss); the 200-item ones are the in-process
            # tests' and the benchmark's (python -m ppf.benchmarks.lossy), a minute each here.
            for _ in range(2):
                last = random_mission(20, rng)
                gcs.upload(last, timeout_s=60.0)
            relay.set_loss(0.0, 0.0)
            assert gcs.download() == last
        counts = relay.counts()
        assert relay.error is None
    assert counts["up_dropped"] > 5 and counts["down_dropped"] > 5  # the loss was real
