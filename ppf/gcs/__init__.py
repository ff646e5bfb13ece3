"""The ground-station side: mission transfer, ``ppf fly`` (and, later, the terminal GCS)."""
