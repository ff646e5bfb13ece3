"""The ground station's widgets, one module per tab and per shared piece: thin views that read
the session (:mod:`ppf.gcs.session`) when the app asks them to redraw, and never touch a link.
Their layout is ``ppf/gcs/app.tcss``."""

from .flight import FlightTab
from .keys import KeyBar
from .messages import MessageLog, MessagesTab
from .mission import MissionTab
from .params import ParamsTab
from .prompt import Prompt
from .replay import ReplayBar
from .track import Track

__all__ = [
    "FlightTab",
    "KeyBar",
    "MessageLog",
    "MessagesTab",
    "MissionTab",
    "ParamsTab",
    "Prompt",
    "ReplayBar",
    "Track",
]
