"""``ppf replay``: the replay clock on a real flight's logs, the exact MAVLink bytes over real UDP,
a log cut short by a killed writer, the figure, the export, one-line errors; and the log readers
on those logs (the indexed reader against python-mcap's, decoding on read against pymavlink's).

One real flight (``ppf fly --duration 30``, about 6 s wall) makes the logs for the whole module.
"""

from __future__ import annotations

import json
import math
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from ppf.protocol import topics
from ppf.protocol.dialect import mavlink
from ppf.protocol.topics import GCS_OUT as GCS_TOPIC
from ppf.protocol.topics import VEHICLE_OUT as VEHICLE_TOPIC
from ppf.telemetry import LogFile, TelemetryLog, read_log
from ppf.telemetry.replay import Replay
from ppf.transport import free_udp_port

NS = 1_000_000_000
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SUMMARY = re.compile(
    r"^(?:interrupted: )?sent (\d+) frames from (\S+) to \S+: ([\d.]+) s of log "
    r"\(([\d.]+)\.\.([\d.]+) s\) in ([\d.]+) s wall at speed ([\d.]+)$"
)


def ppf(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ppf", *args], capture_output=True, text=True, timeout=timeout
    )


def _as_from_a_terminal() -> None:
    """Ctrl-C's default, as a shell gives a foreground command: a test worker may ignore SIGINT,
    and a child inherits an ignored SIGINT (Python then installs no KeyboardInterrupt for it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def ppf_process(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ppf", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_as_from_a_terminal,
    )  # fmt: skip


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("flight")
    run = ppf("fly", "--duration", "30", "--out", str(out), "--json", timeout=120.0)
    assert run.returncode == 0, run.stderr
    paths = [Path(p) for p in json.loads(run.stdout)["logs"]]
    by_name = {p.name: p for p in paths}
    return {"sitl": by_name["sitl.mcap"], "autopilot": by_name["autopilot.mcap"]}


def logged_frames(path: Path, topic: str) -> list[tuple[int, bytes]]:
    """The frames of one topic, read with telemetry's reader (independent of the replay clock)."""
    return [(r.log_time_ns, r.data) for r in read_log(path).records if r.topic == topic]


def parse(stream: bytes) -> list[mavlink.MAVLink_message]:
    parser = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = parser.parse_buffer(stream) or []
    assert all(m.get_type() != "BAD_DATA" for m in msgs)
    return msgs


class UdpListener:
    """A raw UDP socket on loopback, bound before the replay starts so nothing is missed."""

    def __init__(self) -> None:
        self.port = free_udp_port()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # As much buffer as the kernel allows, so a burst waits for us rather than being dropped.
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        self.sock.bind(("127.0.0.1", self.port))
        self.datagrams: list[bytes] = []

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def receive(self, timeout_s: float) -> bool:
        ready, _, _ = select.select([self.sock], [], [], timeout_s)
        if ready:
            self.datagrams.append(self.sock.recv(65535))
        return bool(ready)

    def collect(self, proc: subprocess.Popen, timeout_s: float = 30.0) -> bytes:
        deadline = time.monotonic() + timeout_s
        while proc.poll() is None and time.monotonic() < deadline:
            self.receive(0.05)
        while self.receive(0.2):  # what is still queued after the sender exited
            pass
        return b"".join(self.datagrams)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def listener():
    udp = UdpListener()
    yield udp
    udp.close()


# ---- the replay clock on the real logs -----------------------------------------------------------


def test_from_log_takes_what_the_ground_station_saw(logs):
    replay = Replay.from_log(logs["autopilot"])
    original = logged_frames(logs["autopilot"], GCS_TOPIC)
    assert replay.topic == GCS_TOPIC and replay.complete
    assert len(replay) == len(original)
    # The GCS streams are paced by wall time and the flight runs many times faster, so how many
    # frames there are depends on the machine; what the ground station must have seen does not.
    seen = {m.get_type() for m in parse(b"".join(raw for _, raw in original))}
    assert {"HEARTBEAT", "MISSION_REQUEST_INT", "MISSION_ACK", "STATUSTEXT", "COMMAND_ACK"} <= seen, seen
    assert replay.start_s == original[0][0] / NS and replay.end_s == original[-1][0] / NS
    assert replay.t_s == replay.start_s and not replay.paused and not replay.done
    replay.speed = 100.0
    frames = replay.advance(1e6)  # far past the end: everything, once
    assert frames == [raw for _, raw in original]
    assert replay.done and replay.t_s == replay.end_s and replay.advance(1.0) == []
    assert {m.get_srcSystem() for m in parse(b"".join(frames))} == {1}

    sitl = Replay.from_log(logs["sitl"])  # a SITL log has no GCS link: the vehicle's frames
    assert sitl.topic == VEHICLE_TOPIC
    assert len(sitl) == len(logged_frames(logs["sitl"], VEHICLE_TOPIC)) > 1000


def test_one_wall_second_at_speed_ten_is_ten_log_seconds(logs):
    original = logged_frames(logs["sitl"], VEHICLE_TOPIC)
    start_ns = original[0][0]
    replay = Replay.from_log(logs["sitl"])
    replay.speed = 10
    # The first advance includes the frames logged at the very start (t = 0 here).
    assert replay.advance(1.0) == [raw for t, raw in original if t <= start_ns + 10 * NS]
    assert replay.t_s == pytest.approx(replay.start_s + 10.0, abs=1e-9)
    window = [raw for t, raw in original if start_ns + 10 * NS < t <= start_ns + 15 * NS]
    assert replay.advance(0.5) == window and len(window) > 100


def test_seek_pause_and_history(logs):
    original = logged_frames(logs["sitl"], VEHICLE_TOPIC)
    replay = Replay.from_log(logs["sitl"])
    replay.seek_percent(50)
    middle_s = (replay.start_s + replay.end_s) / 2
    assert replay.t_s == pytest.approx(middle_s, abs=1e-9)
    mid_ns = round(middle_s * NS)
    # No flood of skipped frames: the next advance starts at the seek target ...
    assert replay.advance(0.1) == [raw for t, raw in original if mid_ns <= t <= mid_ns + NS // 10]
    # ... and what was skipped is the history, for a ground station to rebuild its state.
    replay.seek_percent(50)
    assert [raw for _, raw in replay.history()] == [raw for t, raw in original if t < mid_ns]

    replay.pause()
    assert replay.paused and replay.advance(5.0) == [] and replay.t_s == pytest.approx(middle_s, abs=1e-9)
    replay.seek(2.0)  # seeking works while paused, and backwards
    assert replay.t_s == 2.0 and replay.advance(1.0) == []
    replay.toggle()
    assert not replay.paused and replay.advance(0.0) == [raw for t, raw in original if t == 2 * NS]

    replay.seek(-100.0)  # clamped to the log
    assert replay.t_s == replay.start_s and replay.history() == []
    replay.seek(1e9)
    assert replay.t_s == replay.end_s and not replay.done
    assert replay.advance(0.0) == [raw for t, raw in original if t == original[-1][0]]
    assert replay.done


def test_replay_semantics_on_known_frames():
    f = [bytes([0xFD, i]) for i in range(5)]
    replay = Replay([(0, f[0]), (NS, f[1]), (NS, f[2]), (3 * NS, f[3]), (4 * NS, f[4])])
    assert replay.duration_s == 4.0 and replay.next_s == 0.0
    assert replay.advance(1.0) == f[:3]  # the start, and (0 s, 1 s]
    assert replay.advance(1.0) == [] and replay.advance(1.0) == [f[3]]
    replay.seek(1.0)
    assert replay.history() == [(0.0, f[0])]
    assert replay.advance_timed(0.0) == [(1.0, f[1]), (1.0, f[2])]
    replay.speed = 0.5
    assert replay.advance(4.0) == [f[3]] and replay.t_s == 3.0
    # Frames out of time order are put in order; frames at the same time keep theirs.
    unordered = Replay([(2, f[1]), (1, f[0]), (2, f[2])])
    assert unordered.advance(0.0) == [f[0]] and unordered.advance(1.0) == [f[1], f[2]]


@pytest.mark.parametrize("speed", [0, 0.09, 100.1, -1, math.nan, math.inf, True, "2"])
def test_speed_out_of_range_is_refused(speed):
    replay = Replay([(0, b"\xfd"), (NS, b"\xfd")])
    with pytest.raises(ValueError, match="speed"):
        replay.speed = speed
    assert replay.speed == 1.0


def test_speed_limits_are_inclusive_and_bad_seeks_are_refused():
    replay = Replay([(0, b"\xfd"), (NS, b"\xfd")])
    replay.speed = 0.1
    replay.speed = 100
    assert replay.speed == 100.0
    for bad in (-1, 100.5, math.nan):
        with pytest.raises(ValueError, match="percent"):
            replay.seek_percent(bad)
    with pytest.raises(ValueError):
        replay.seek(math.nan)
    with pytest.raises(ValueError):
        replay.advance(-0.1)


def test_a_log_without_frames_or_not_mcap_is_one_clear_error(tmp_path):
    empty = tmp_path / "internals-only.mcap"
    with TelemetryLog(empty, source="test") as log:
        log.json("/autopilot/internals", 0, {"delta_a": 0.0})
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    for path in (empty, text, tmp_path / "missing.mcap", tmp_path):
        with pytest.raises(ValueError) as err:
            Replay.from_log(path)
        message = str(err.value)
        assert str(path.name) in message and "\n" not in message
    with pytest.raises(ValueError, match="no MAVLink frames"):
        Replay([])


def test_a_log_cut_short_still_replays(logs, tmp_path):
    original = logged_frames(logs["autopilot"], GCS_TOPIC)
    data = logs["autopilot"].read_bytes()
    cut = tmp_path / "killed.mcap"
    # As if SIGKILLed 60 % of the way through (and past the first chunk: see _first_chunk_end).
    cut.write_bytes(data[: max(_first_chunk_end(data) + 10, int(len(data) * 0.6))])
    replay = Replay.from_log(cut)
    assert not replay.complete and replay.topic == GCS_TOPIC
    assert 0 < len(replay) < len(original)
    assert replay.end_s < original[-1][0] / NS
    replay.speed = 100
    # Recovery keeps every record up to the break: a prefix of the original, nothing altered.
    assert replay.advance(1e6) == [raw for _, raw in original[: len(replay)]]


# ---- the MAVLink stream over real UDP ------------------------------------------------------------


@pytest.mark.parametrize(
    "kind, start",
    [("sitl", None), ("autopilot", "50%"), ("cut", None)],
    ids=["sitl-whole-log", "autopilot-from-the-middle", "autopilot-cut-short"],
)
def test_the_stream_is_the_logged_bytes_in_order(logs, listener, tmp_path, kind, start):
    if kind == "cut":
        data = logs["autopilot"].read_bytes()
        log = tmp_path / "killed.mcap"
        log.write_bytes(data[: max(_first_chunk_end(data) + 10, int(len(data) * 0.6))])
        topic = GCS_TOPIC
    else:
        log = logs[kind]
        topic = VEHICLE_TOPIC if kind == "sitl" else GCS_TOPIC
    original = logged_frames(log, topic)
    from_ns = original[0][0]
    if start is not None:  # 50 %: the middle of the log's span
        from_ns += round((original[-1][0] - original[0][0]) * 0.5)
    expected = [(t, raw) for t, raw in original if t >= from_ns]
    args = ["replay", str(log), "--to", listener.url, "--speed", "100"]
    if start is not None:
        args += ["--start", start]
    proc = ppf_process(*args)
    received = listener.collect(proc)
    stdout, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    assert ("cut short" in stderr) == (kind == "cut")

    # Loopback UDP does not drop at this rate and the socket was bound first: every byte arrives.
    assert received == b"".join(raw for _, raw in expected)
    msgs = parse(received)
    assert [bytes(m.get_msgbuf()) for m in msgs] == [raw for _, raw in expected]
    # The autopilot streams to its GCS on the wall clock, so a flat-out flight logs few frames.
    assert len(msgs) > (1000 if kind == "sitl" else 10)
    if topic == GCS_TOPIC:
        assert {m.get_srcSystem() for m in msgs} == {1}  # the autopilot, as its GCS saw it

    match = SUMMARY.match(stdout.strip().splitlines()[-1])
    assert match, stdout
    assert int(match[1]) == len(expected) and match[2] == topic
    log_s, wall_s = float(match[3]), float(match[6])
    # The log time played: from the start position (not the first frame after it) to the end.
    assert float(match[4]) == pytest.approx(from_ns / NS, abs=0.01)  # 0.01 s: 2 decimals printed
    assert log_s == pytest.approx((expected[-1][0] - from_ns) / NS, abs=0.01)
    # Paced, never early: the wall time is at least log time / speed (0.01 s: the 2-decimal print);
    # and at ×100, not at ×1: a tenth of the log's time leaves a busy machine 10× the room.
    assert log_s / 100 - 0.01 <= wall_s < log_s / 10


def test_ctrl_c_ends_the_stream_cleanly(logs, listener):
    proc = ppf_process("replay", str(logs["sitl"]), "--to", listener.url, "--speed", "1")
    deadline = time.monotonic() + 20
    while not listener.datagrams and time.monotonic() < deadline and proc.poll() is None:
        listener.receive(0.05)
    assert listener.datagrams, "the replay sent nothing"
    while len(listener.datagrams) < 5 and proc.poll() is None:  # streaming, mid-log
        listener.receive(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 130
    assert "Traceback" not in stderr, stderr
    match = SUMMARY.match(stdout.strip().splitlines()[-1])
    assert match and stdout.startswith("interrupted: sent"), stdout
    # At speed 1 it was stopped early: well short of the 30 s log.
    assert int(match[1]) > 0 and float(match[3]) < 10.0


# ---- the figure, and the command line's errors ---------------------------------------------------


@pytest.mark.parametrize("kind", ["sitl", "autopilot"])
def test_plot_writes_a_png(logs, tmp_path, kind):
    out = tmp_path / "figs" / f"{kind}.png"
    run = ppf("replay", str(logs[kind]), "--plot", str(out))
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == str(out)
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 20_000


def _figure(log: Path):
    from ppf.figures import flight_figure, flight_series

    return flight_figure(flight_series(LogFile(log), log), log.name)


def _by_gid(ax, gid: str) -> list:
    return [a for a in ax.get_children() if a.get_gid() == gid]


def test_the_plot_draws_the_mission_the_autopilot_flew_and_its_modes(logs):
    import matplotlib.pyplot as plt

    fig = _figure(logs["autopilot"])
    try:
        track, altitude, lateral, actuators = fig.axes[:4]
        # The paper's circle: one unlimited loiter, radius 120 m about item 0, flown from home,
        # which is on the circle, so the reference path is the circle alone.
        (items,) = _by_gid(track, "mission items")
        (centre_e,), (centre_n,) = items.get_xdata(), items.get_ydata()
        assert [t.get_text() for t in _by_gid(track, "item number")] == ["0"]
        (reference,) = _by_gid(track, "reference")
        radii = np.hypot(reference.get_xdata() - centre_e, reference.get_ydata() - centre_n)
        assert len(radii) > 100 and np.allclose(radii, 120.0, atol=0.01)  # 1 cm: 1e-7° on the wire
        (start,) = _by_gid(track, "start")
        assert np.hypot(start.get_xdata()[0], start.get_ydata()[0]) < 1.0  # at home
        assert len(_by_gid(track, "direction")) >= 2  # the path's way round and the flight's
        assert track.get_xlabel() == "east of home / m" and track.get_ylabel() == "north of home / m"
        assert track.get_aspect() == 1.0
        # ppf fly starts the mission at once: the whole flight is one span of auto, on each time plot.
        for ax in (altitude, lateral, actuators):
            (span,) = _by_gid(ax, "mode auto")
            x0, x1 = span.get_x(), span.get_x() + span.get_width()
            assert x0 == 0.0 and x1 == pytest.approx(30.0, abs=0.05)  # to the last 50 Hz tick
        assert "mode: auto" in [t.get_text() for t in altitude.get_legend().get_texts()]
    finally:
        plt.close(fig)


def test_the_sitl_plot_has_the_truth_cross_track_error(logs):
    import matplotlib.pyplot as plt

    from ppf.figures import flight_series

    sitl = flight_series(LogFile(logs["sitl"]), logs["sitl"])
    fig = _figure(logs["sitl"])
    try:
        lateral = fig.axes[2]
        (curve,) = [line for line in lateral.get_lines() if line.get_label().startswith("truth")]
        e_p = np.asarray(curve.get_ydata(), dtype=float)
        assert np.isfinite(e_p).sum() == len(e_p) > 1000  # from the mission's start, every tick
        assert fig.axes[0].get_title().startswith("horizontal track") and _by_gid(fig.axes[0], "reference")
    finally:
        plt.close(fig)
    assert sitl.mission_from == "autopilot.mcap"
    # The truth's error is the autopilot's own where it measures one (after control starts):
    # they differ by what GPS over MAVLink loses (1e-7° ≈ 1 cm steps; 6.5 mm seen over the
    # 400 s circle), so 5 cm.
    autopilot = LogFile(logs["autopilot"]).columns(topics.AUTOPILOT_INTERNALS, ("cross_track_m",))
    measured = np.asarray(autopilot["cross_track_m"], dtype=float)
    k = np.isfinite(measured)
    assert k.sum() > 100
    truth = np.interp(autopilot.t_s[k], sitl.cross_track_t_s, sitl.cross_track_m)
    assert np.max(np.abs(truth - measured[k])) < 0.05


def test_a_sitl_log_on_its_own_says_why_it_has_no_cross_track_error(logs, tmp_path):
    import matplotlib.pyplot as plt

    alone = tmp_path / "sitl.mcap"
    alone.write_bytes(logs["sitl"].read_bytes())
    fig = _figure(alone)
    try:
        said = " ".join(t.get_text() for t in fig.axes[2].texts)
        assert "a SITL log has no mission" in said and "autopilot.mcap" in said
    finally:
        plt.close(fig)


def test_the_lateral_figures_say_when_they_clip():
    import matplotlib.pyplot as plt

    from ppf.figures import LATERAL_VIEW_M, _lateral_view

    t = np.linspace(0.0, 100.0, 1001)
    fig, (clipped, inside) = plt.subplots(2)
    try:
        _lateral_view(clipped, [(t, 108.0 * np.exp(-(((t - 27.0) / 5.0) ** 2)))])
        _lateral_view(inside, [(t, 5.0 * np.sin(t))])
        assert clipped.get_ylim() == inside.get_ylim() == (-LATERAL_VIEW_M, LATERAL_VIEW_M)
        (note,) = _by_gid(clipped, "clip note")
        assert note.get_text() == "clipped at ±25 m: the error reaches +108 m at 27 s"
        assert not _by_gid(inside, "clip note")
    finally:
        plt.close(fig)


@pytest.mark.parametrize(
    "args, says",
    [
        (["{missing}", "--to", "udpout:127.0.0.1:9"], "no such file"),
        (["{text}", "--to", "udpout:127.0.0.1:9"], "not an MCAP file"),
        (["{log}", "--to", "udpout:127.0.0.1:9", "--speed", "0"], "--speed"),
        (["{log}", "--to", "udpout:127.0.0.1:9", "--start", "150%"], "--start"),
        (["{log}"], "needs a terminal"),  # LOG alone opens the ground station, which needs one
        (["{log}", "--export", "{log}"], "is the log being exported"),
    ],
    ids=["missing-file", "text-file", "speed-0", "start-past-the-end", "no-terminal", "export-onto-itself"],
)
def test_bad_input_is_one_line_and_exit_2(logs, tmp_path, args, says):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    names = {"missing": str(tmp_path / "nope.mcap"), "text": str(text), "log": str(logs["sitl"])}
    run = ppf("replay", *(a.format(**names) for a in args))
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ppf replay: error:") and says in lines[0], run.stderr


def test_the_operators_lines_stay_in_time_order_after_a_seek_back():
    from ppf.gcs.sources import ReplaySource, uploaded_missions

    log = Path(__file__).parent / "data" / "gcs-s-path.mcap"
    contents = read_log(log)
    replay = Replay.from_contents(contents, log)
    source = ReplaySource(replay, uploaded_missions(contents))
    source.seek(100.0)
    source.session.model.event(source.now(), "operator: a note at 100 s")
    source.seek(20.0)
    notes = [m for m in source.session.model.messages if m.text == "operator: a note at 100 s"]
    assert len(notes) == 1 and notes[0].t_s == pytest.approx(20.0)  # kept, and not in the future
    times = [m.t_s for m in source.session.model.messages]
    assert times == sorted(times)
    source.seek(140.0)  # forward: the log's later lines go after the note, not before it
    times = [m.t_s for m in source.session.model.messages]
    assert times == sorted(times) and len(times) > len(notes)


# ---- the log readers and the export on the real logs -----------------------------------------------


def python_mcap_records(path: Path) -> list[tuple]:
    """Every message of a file as python-mcap reads it, CRCs checked: the independent reader.
    Its log times less the ``ppf`` metadata's start epoch (0 in a log from before) are sim time."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        epoch = int({m.name: m.metadata for m in reader.iter_metadata()}["ppf"].get("start_epoch_ns", 0))
        return [
            (c.topic, m.log_time - epoch, c.message_encoding, s.name if s else "", bytes(m.data))
            for s, c, m in reader.iter_messages(log_time_order=False)
        ]


def nulls(value):
    """What JSON keeps of a value: NaN and infinity are null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: nulls(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [nulls(v) for v in value]
    return value


def assert_column(column, expected: list) -> None:
    """A numpy column (NaN for null) against decoded values (None for null)."""
    if isinstance(column, list):
        assert column == expected
    elif column.dtype.kind == "f":
        want = np.array([[math.nan if x is None else x for x in v] if isinstance(v, list) else
                         (math.nan if v is None else v) for v in expected], dtype=float)  # fmt: skip
        np.testing.assert_array_equal(column, want)
    else:
        assert column.tolist() == expected


def test_the_indexed_reader_reads_what_python_mcap_reads(logs):
    old_format = Path(__file__).parent / "data" / "gcs-s-path.mcap"  # written by the writer before
    for path in (*logs.values(), old_format):
        log = LogFile(path)
        stored = [
            (r.topic, r.log_time_ns, r.message_encoding, r.schema_name, r.data)
            for r in log.iter_records(log.topics)
        ]
        assert stored == python_mcap_records(path) and len(stored) > 200
    for path, flat in ((logs["sitl"], topics.SITL_TRUTH), (logs["autopilot"], topics.AUTOPILOT_INTERNALS)):
        everything = read_log(path).records
        some = [
            flat,
            topics.VEHICLE_IN,
            "/mavlink/vehicle/out/ATTITUDE",
            "/mavlink/vehicle/in/HIL_ACTUATOR_CONTROLS",
        ]
        picked = read_log(path, some).records
        assert picked == tuple(r for r in everything if r.topic in some)  # a topic read alone: the same
        assert {r.topic for r in picked} >= {flat, topics.VEHICLE_IN}
        # A flat topic's columns, straight from its ROS 1 bytes, are its records' values.
        rows = [r for r in everything if r.topic == flat]
        columns = LogFile(path).columns(flat)
        assert columns.t_ns.tolist() == [r.log_time_ns for r in rows] and len(rows) > 1000
        assert set(columns.values) == set(rows[0].decoded)
        for name, column in columns.values.items():
            assert_column(column, [r.decoded[name] for r in rows])


def test_frames_decoded_on_read_are_what_pymavlink_decodes(logs):
    pymav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    for path in logs.values():
        records = read_log(path).records
        decoded_topics: dict[str, list] = {}
        frames = [i for i, r in enumerate(records) if r.message_encoding == "mavlink2"]
        assert len(frames) > 1000
        for i in frames:
            frame, made = records[i], records[i + 1]  # each frame's decoded record right after it
            msg = pymav.decode(bytearray(frame.data))
            assert (made.topic, made.log_time_ns) == (f"{frame.topic}/{msg.get_type()}", frame.log_time_ns)
            assert made.message_encoding == "json" and made.decoded == nulls(msg.to_dict())
            assert json.loads(made.data) == made.decoded
            decoded_topics.setdefault(made.topic, []).append(made)
        # Many frames at once as numpy columns, from the payload bytes: the same values.
        log = LogFile(path)
        for topic, made in decoded_topics.items():
            columns = log.columns(topic)
            assert columns.t_ns.tolist() == [r.log_time_ns for r in made]
            assert set(columns.values) == set(made[0].decoded) - {"mavpackettype"}
            for name, column in columns.values.items():
                assert_column(column, [r.decoded[name] for r in made])
        assert {"/mavlink/vehicle/in/GLOBAL_POSITION_INT", "/mavlink/vehicle/out/ATTITUDE"} & set(
            decoded_topics
        )


def test_export_writes_every_frame_decoded_for_foxglove(logs, tmp_path):
    out = tmp_path / "export" / "decoded.mcap"
    run = ppf("replay", str(logs["autopilot"]), "--export", str(out))
    assert run.returncode == 0, run.stderr
    said = re.match(rf"^{re.escape(str(out))}: (\d+) records, (\d+) frames decoded$", run.stdout.strip())
    assert said, run.stdout
    with open(out, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert {m.name: m.metadata for m in reader.iter_metadata()}["ppf"]["mavlink_decoded"] == "in file"
        got = list(reader.iter_messages(log_time_order=False))
    frames = [i for i, (_, c, _) in enumerate(got) if c.message_encoding == "mavlink2"]
    assert len(got) == int(said[1]) + int(said[2]) and len(frames) == int(said[2]) > 1000
    for i in frames:  # each frame, then its decoded record on a json channel with its schema
        _, channel, message = got[i]
        schema, decoded, record = got[i + 1]
        name = decoded.topic.rsplit("/", 1)[1]
        assert decoded.topic == f"{channel.topic}/{name}" and decoded.message_encoding == "json"
        assert (schema.name, schema.encoding) == (f"mavlink.{name}", "jsonschema")
        assert record.log_time == message.log_time
        fields = json.loads(record.data)
        assert fields["mavpackettype"] == name and set(fields) == set(json.loads(schema.data)["properties"])
    for schema, channel, message in got:
        assert schema is not None and channel.schema_id == schema.id  # every channel has a schema
        if channel.message_encoding == "json":
            json.loads(message.data)  # Foxglove's json channels: valid JSON, every one
    # Read back, the export is the log as the reader gives it: the decoded records now stored.
    assert read_log(out).records == read_log(logs["autopilot"]).records


def _first_chunk_end(data: bytes) -> int:
    """Where an MCAP file's first Chunk record ends: records are opcode, u64 length, body."""
    pos = 8  # past the magic
    while True:
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        pos += 9 + length
        if opcode == 0x06:  # Chunk
            return pos


def test_a_real_log_cut_anywhere_recovers_what_came_before(logs, tmp_path):
    whole = read_log(logs["sitl"]).records
    truth = LogFile(logs["sitl"]).columns(topics.SITL_TRUTH, ("t_s", "x_N_m"))
    data = logs["sitl"].read_bytes()
    cut = tmp_path / "killed.mcap"
    # A chunk cut short is lost whole, so a cut recovers something only after the first chunk;
    # how many chunks a 30 s flight makes depends on its wall time (a flush every 0.5 s of it).
    first = _first_chunk_end(data)
    for size in (first + 10, max(first + 10, int(len(data) * 0.7)), len(data) - 40):  # last: in the footer
        cut.write_bytes(data[:size])
        part = read_log(cut)
        assert not part.complete and part.stop_reason
        assert 0 < len(part.records) <= len(whole) and part.records == whole[: len(part.records)]
        columns = LogFile(cut).columns(topics.SITL_TRUTH, ("t_s", "x_N_m"))
        n = len(columns)
        assert n > 0 and columns.t_ns.tolist() == truth.t_ns[:n].tolist()
        np.testing.assert_array_equal(columns["x_N_m"], truth["x_N_m"][:n])
    assert len(part.records) == len(whole)  # cut inside the footer: every record is there
