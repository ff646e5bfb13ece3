"""Per-channel controllers: the LESO, the paper's sliding-mode law, the LADRC baseline and
the reference prefilter. Small, pure, synchronous objects with ``reset()`` and ``step()``;
plain floats, no numpy (they run at up to 100 Hz in Python)."""

from .ladrc import Ladrc, LadrcGains
from .leso import Leso
from .prefilter import Prefilter
from .smc import SMC_LAWS, SlidingMode, SmcGains, sign

__all__ = ["SMC_LAWS", "Ladrc", "LadrcGains", "Leso", "Prefilter", "SlidingMode", "SmcGains", "sign"]
