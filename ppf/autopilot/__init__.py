"""The flight computer and ``ppf autopilot``: guidance, LESO + sliding-mode control (LADRC as the
baseline), modes, missions and failsafes (:mod:`.flight`), and the autopilot process between a
vehicle link (the SITL or a Pixhawk: :mod:`.vehicle_link`) and a GCS link (:mod:`.gcs_server`).
Speaks to the simulator and to ground stations only through :mod:`ppf.protocol`; never imports
``ppf.sitl`` or ``ppf.gcs``."""
