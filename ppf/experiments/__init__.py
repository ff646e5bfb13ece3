"""The paper's scenarios run in-process: the flight computer and the model wired together
directly (no sockets), deterministic and fast. Metrics, figures and the report live here."""
