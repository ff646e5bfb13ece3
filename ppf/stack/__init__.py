"""The whole stack on one machine: ``ppf fly``, its process launcher and a small synchronous GCS.

- :mod:`.launcher`: ``ppf sitl`` + ``ppf autopilot`` as processes, wired over UDP or pty pairs;
- :mod:`.client`: a blocking ground station (upload, set mode, wait for a message or for sim
  time) with typed failures, on the same session logic as ``ppf gcs``;
- :mod:`.fly`: ``ppf fly``, flown the way a user would fly it, and its summary from the SITL's
  truth log (:mod:`.summary`).

Above every other package: it starts the processes and talks to them as a GCS; experiments stay
in-process (:mod:`ppf.experiments`).
"""
