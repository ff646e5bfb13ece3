"""The MAVLink interface of ppf, as pure code: what every process says and how it reads what it hears.

Owns, in one place for the SITL, the autopilot, the ground station and the tools:

- :mod:`.dialect`: MAVLink 2 with common.xml, chosen once, without touching the environment;
- :mod:`.ids`: the system and component ids each process speaks as;
- :mod:`.modes`: the flight modes and their PX4-style custom-mode encoding, both ways;
- :mod:`.parameters`: the autopilot's parameter schema (name, type, range, unit, description)
  and the parameter wire helpers (names, PX4's bytewise integers);
- the paired codecs, each encoder next to its decoder: :mod:`.sensors` (a flight controller's
  telemetry, SI ↔ MAVLink's scaled integers), :mod:`.actuators` (brake and throttle commands,
  per backend), :mod:`.statustext` (chunking and joining), :mod:`.missions` (mission items);
- :mod:`.inbound`: the range check every received message passes before it is used;
- :mod:`.severity` and :mod:`.topics`: STATUSTEXT severities and the log's topic names.

Nothing here opens a socket or reads a clock; the links are :mod:`ppf.transport`'s. The MAVLink
interface as a user sees it is described in ``docs/mavlink.md``.
"""
