"""What the operator types into the ground station's prompts, parsed: pure functions that give
the values or a one-line reason (a ValueError), so a slip of the finger is one message."""

from __future__ import annotations

from ppf.telemetry.replay import StartAt, parse_start


def parse_number(name: str, text: str) -> float:
    """A parameter's new value."""
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{name}: {text!r} is not a number") from None


def parse_item_edit(seq: int, text: str, loiter: bool) -> tuple[float, float | None] | None:
    """``ALT`` (or ``ALT RADIUS`` for a loiter, a comma allowed between): (altitude, radius or
    None); None for a blank answer (nothing to do)."""
    parts = text.replace(",", " ").split()
    if not parts:
        return None
    expected = 2 if loiter else 1
    try:
        if len(parts) > expected:
            raise ValueError
        alt = float(parts[0])
        radius = float(parts[1]) if len(parts) > 1 else None
    except ValueError:
        raise ValueError(f"item {seq}: {text!r}: expected ALT{' [RADIUS]' if loiter else ''}") from None
    return alt, radius


def parse_goto(text: str, start_s: float, duration_s: float) -> float:
    """A replay position: log seconds (``120``, ``120s``) or a percentage (``50%``), as log time."""
    try:
        start: StartAt = parse_start(text.removesuffix("s"))
    except ValueError as exc:
        raise ValueError(str(exc).replace("--start", "go to")) from None
    return start_s + duration_s * start.value / 100.0 if start.percent else start.value


__all__ = ["parse_goto", "parse_item_edit", "parse_number"]
