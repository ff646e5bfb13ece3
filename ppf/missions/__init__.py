"""Missions: the mission model (MAVLink mission items), line/arc path geometry in a local NE
frame, and the WGS84 ↔ local conversion. Pure code; used by the autopilot, the GCS and the
experiments alike."""
