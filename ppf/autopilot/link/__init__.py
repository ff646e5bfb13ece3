"""The autopilot's links: the vehicle link (a flight controller or the SITL) and the GCS link."""
