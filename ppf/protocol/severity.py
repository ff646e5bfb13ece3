"""STATUSTEXT severities (MAV_SEVERITY, common.xml): 0 is the most severe, 7 the least."""

from __future__ import annotations

from .dialect import enum_name, mavlink

EMERGENCY = mavlink.MAV_SEVERITY_EMERGENCY
ALERT = mavlink.MAV_SEVERITY_ALERT
CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
ERROR = mavlink.MAV_SEVERITY_ERROR
WARNING = mavlink.MAV_SEVERITY_WARNING
NOTICE = mavlink.MAV_SEVERITY_NOTICE
INFO = mavlink.MAV_SEVERITY_INFO
DEBUG = mavlink.MAV_SEVERITY_DEBUG


def severity_name(severity: int) -> str:
    """``"warning"`` for MAV_SEVERITY_WARNING, the number for an unknown one."""
    return enum_name("MAV_SEVERITY", severity).lower()
