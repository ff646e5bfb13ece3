"""A lockstep tick nobody answers: said within seconds, with the likely cause named.

Owns what ``ppf sitl`` knows about an unanswered tick and the one line it says about it. A
lockstep SITL waits at a tick until the autopilot answers; without a word, a wrong command line
(``ppf autopilot --backend ardupilot`` without ``--lockstep``: an autopilot that never steps on a
held clock) looks like a hang at t = 0. So after :data:`WARN_AFTER_S` of wall time without an
answer, and every :data:`REPEAT_S` after while it lasts, the SITL says which tick waits, for how
long, and why it thinks so, from what it heard on the link:

- a "holding" HEARTBEAT from the autopilot (:mod:`ppf.protocol.lockstep`) since the tick went
  out: the tick is held on purpose (``--wait-for-auto``): said once, as a note;
- a HIL_ACTUATOR_CONTROLS for another time: an autopilot that is not in lockstep with us;
- actuator commands that set some outputs but not all three, or none we have (a servo map);
- frames from the autopilot, but never an actuator command: an autopilot that does not step on
  a held clock (``--lockstep`` missing) — or, if it answered earlier ticks, one that stopped;
- nothing from the autopilot, or frames from others only: no autopilot on this link.

Only the slow paths feed it (frames that are not a tick's answer, refused strangers); the
answering path of every tick is untouched. Wall time is passed in.
"""

from __future__ import annotations

import math

from ppf.protocol import actuators
from ppf.protocol.dialect import enum_name
from ppf.protocol.lockstep import is_holding

WARN_AFTER_S = 5.0  # an unanswered tick is said after this much wall time (a re-send is each 1 s)
REPEAT_S = 10.0  # and again this often while it stays unanswered
OUTPUT_NAMES = {actuators.LEFT: "left brake", actuators.RIGHT: "right brake", actuators.THROTTLE: "throttle"}
NOT_LOCKSTEP = (
    "ppf autopilot answers a lockstep SITL's ticks only with --lockstep: the default for --backend "
    "sitl, to be given for ardupilot, px4 and rc-override; or run ppf sitl --realtime"
)


def _label(msg) -> str:
    """A frame's kind as a line names it: a command by its MAV_CMD name."""
    kind = msg.get_type()
    return enum_name("MAV_CMD", msg.command) if kind in ("COMMAND_LONG", "COMMAND_INT") else kind


class TickWatch:
    """Feed it what the autopilot sent besides answers (:meth:`frame`, :meth:`stale`) and the
    strangers refused (:meth:`stranger`); :meth:`check` while a tick waits."""

    def __init__(self) -> None:
        self.heard_s: dict[str, float] = {}  # frames from the autopilot by kind: when last heard
        self.commanded_s = -math.inf  # the last actuator command heard (answering or not)
        self.holding_s = -math.inf  # the last "holding" heartbeat
        self.stale_s, self.stale_us = -math.inf, 0  # the last HIL_ACTUATOR_CONTROLS for another tick
        self.strangers = 0  # frames refused as not the autopilot's
        self.tick = -1  # the tick the next line is about
        self.next_say_s = math.inf

    def frame(self, msg, now_s: float) -> None:
        """A frame from the autopilot that did not answer a tick by itself."""
        self.heard_s[_label(msg)] = now_s
        if actuators.is_command(msg):
            self.commanded_s = now_s
        elif is_holding(msg):
            self.holding_s = now_s

    def stale(self, time_usec: int, now_s: float) -> None:
        """A HIL_ACTUATOR_CONTROLS that answers another tick than the one waiting."""
        self.stale_s, self.stale_us = now_s, time_usec
        self.commanded_s = now_s

    def stranger(self) -> None:
        self.strangers += 1

    def check(
        self, now_s: float, tick: int, t_s: float, sent_s: float, outputs_set: set[int], answered_any: bool
    ) -> str | None:
        """The line to say now about tick ``tick`` (at sim time ``t_s``, its bundle first sent at
        wall time ``sent_s``, waiting still), or None: not yet, or said recently."""
        if tick != self.tick:
            self.tick, self.next_say_s = tick, sent_s + WARN_AFTER_S
        if now_s < self.next_say_s:
            return None
        waited = f"tick {tick} (t = {t_s:.2f} s)"
        if self.holding_s >= sent_s:
            self.next_say_s = math.inf  # a note, once: the autopilot said why
            return (
                f"{waited} held by the autopilot for {now_s - sent_s:.0f} s, on purpose: it waits for "
                "a mission to start (ppf autopilot --wait-for-auto)"
            )
        self.next_say_s = now_s + REPEAT_S
        cause = self._cause(now_s, sent_s, outputs_set, answered_any)
        return f"{waited} unanswered for {now_s - sent_s:.0f} s: {cause}"

    def _cause(self, now_s: float, sent_s: float, outputs_set: set[int], answered_any: bool) -> str:
        if self.stale_s >= sent_s:
            return (
                f"HIL_ACTUATOR_CONTROLS came for t = {self.stale_us / 1e6:.2f} s, not this tick: the "
                "autopilot is not in lockstep with this SITL (ppf autopilot --lockstep, or ppf sitl "
                "--realtime)"
            )
        if outputs_set:
            done = " and ".join(OUTPUT_NAMES[i] for i in sorted(outputs_set))
            missing = " and ".join(n for i, n in OUTPUT_NAMES.items() if i not in outputs_set)
            return (
                f"actuator commands set only the {done}, not the {missing}: a tick is answered once "
                "all three are set (ppf sitl takes servos 1, 2, 3: see ppf autopilot --servos)"
            )
        if self.commanded_s >= sent_s:
            return (
                "actuator commands came but set no output ppf sitl has (it takes servos 1, 2, 3 and "
                "channels 1, 2, 3: see ppf autopilot --servos)"
            )
        last_s = max(self.heard_s.values(), default=-math.inf)
        if answered_any and last_s < sent_s:
            return (
                "nothing from the autopilot since the tick went out (it answered every tick before) — "
                "has it stopped?"
            )
        if self.heard_s:
            kinds = ", ".join(sorted(self.heard_s, key=self.heard_s.__getitem__))
            return (
                f"heard from the autopilot ({kinds}; last {now_s - last_s:.0f} s ago) but no actuator "
                f"command — is it running with --lockstep? ({NOT_LOCKSTEP})"
            )
        if self.strangers:
            return (
                f"only frames from others than the autopilot ({self.strangers} refused, said above) — is "
                "ppf autopilot running, with --vehicle on this link?"
            )
        return "nothing heard on the link — is ppf autopilot running, with --vehicle on this link?"
