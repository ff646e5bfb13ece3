"""Parameter files: a vehicle's parameters saved, and read back to be loaded onto it.

Owns the two formats a ground station meets:
- QGroundControl's (``.params``): ``#`` comments, then one tab-separated line per parameter,
  ``vehicle-id  component-id  NAME  value  MAV_PARAM_TYPE``. This is what :func:`write_params`
  writes.
- ArduPilot's and MAVProxy's (``.parm``): ``NAME value`` or ``NAME,value``, ``#`` comments.

:func:`read_params` accepts either, line by line. A malformed line, a name MAVLink cannot carry
(over 16 characters), a value that is not a finite float32, or a name given twice gives a
:class:`ParamFileError` naming the file and line; nothing is returned then. Values are written
with 9 significant digits, which round-trips every float32 exactly; integer parameters (PX4's
INT32 can have 10 digits) as integers, which QGC's loader needs. A UTF-8 byte-order mark, as
Windows editors write, is skipped.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

from ppf.protocol.parameters import FLOAT32_MAX, INTEGER_TYPES

_NAME = re.compile(r"^[A-Za-z0-9_]{1,16}$")


class ParamFileError(ValueError):
    """A parameter file that cannot be read; the message names the file and the line."""


def write_params(
    path: str | Path, params: Mapping[str, tuple[float, int]], vehicle: tuple[int, int] = (1, 1)
) -> None:
    """QGroundControl's format; ``params`` maps name → (value, MAV_PARAM_TYPE), written by name."""
    sysid, compid = vehicle
    lines = [
        f"# Onboard parameters for Vehicle {sysid}",
        "#",
        "# Vehicle-Id Component-Id Name Value Type",
    ]
    for name, (value, kind) in sorted(params.items()):
        text = str(int(value)) if kind in INTEGER_TYPES and float(value).is_integer() else f"{value:.9g}"
        lines.append(f"{sysid}\t{compid}\t{name}\t{text}\t{kind}")
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_params(path: str | Path) -> dict[str, float]:
    """name → value from a QGC or ArduPilot/MAVProxy parameter file."""
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ParamFileError(f"{path}: not a text file") from None
    except OSError as exc:
        raise ParamFileError(f"{path}: {exc.strerror or exc}") from None
    values: dict[str, float] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.split("\t") if "\t" in line else re.split(r"[,\s]+", line)
        fields = [f.strip() for f in fields if f.strip()]
        if len(fields) == 5:  # QGC: vehicle, component, name, value, type
            name, value_text = fields[2], fields[3]
        elif len(fields) == 2:  # ArduPilot / MAVProxy: name, value
            name, value_text = fields
        else:
            raise ParamFileError(f"{path}:{number}: not NAME VALUE, nor QGC's 5 columns: {raw.strip()!r}")
        name = name.upper()  # MAVProxy writes and reads names in any case; vehicles' are upper
        if not _NAME.match(name):
            raise ParamFileError(f"{path}:{number}: {name!r} is not a parameter name (A-Z, 0-9, _; ≤ 16)")
        try:
            value = float(value_text)
        except ValueError:
            raise ParamFileError(f"{path}:{number}: {name}: {value_text!r} is not a number") from None
        if not math.isfinite(value) or abs(value) > FLOAT32_MAX:
            raise ParamFileError(f"{path}:{number}: {name}: {value_text} cannot be sent (float32)")
        if name in values:
            raise ParamFileError(f"{path}:{number}: {name} is given twice")
        values[name] = value
    if not values:
        raise ParamFileError(f"{path}: no parameters in it")
    return values
