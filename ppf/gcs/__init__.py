"""The ground station: ``ppf gcs`` (a Textual terminal UI, :mod:`.app` and :mod:`.widgets`) and
``ppf replay`` (:mod:`.cli`), on plain-Python state — the vehicle as the GCS sees it
(:mod:`.model`), the operator's session (:mod:`.session`), the mission transfers
(:mod:`.transfer`) — fed by a live link or a replayed log (:mod:`.sources`). Knows the
autopilot only through :mod:`ppf.protocol`."""
