"""The paper's scenarios run in-process: the flight computer and the model wired together
directly (no sockets), deterministic and fast — circle, S-path, Monte-Carlo, the 1 Hz rig, the
tuning protocol, the wind-step bound, the linear stability table — with their metrics and the
report (``ppf experiment``). Figures are :mod:`ppf.figures`'; full-stack flights, :mod:`ppf.stack`'s."""
