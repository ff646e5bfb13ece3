"""The package structure holds: every package imports only the layers below it (the contract in
pyproject.toml, checked by import-linter's ``lint-imports``), and no module imports itself back
through a chain of others (grimp's import graph)."""

from __future__ import annotations

from pathlib import Path

import grimp
from importlinter.cli import EXIT_STATUS_SUCCESS, lint_imports

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_each_package_imports_only_the_layers_below_it():
    # gcs and sitl never import autopilot (nor back): they meet it only through ppf.protocol.
    assert lint_imports(config_filename=str(PYPROJECT), no_cache=True, no_logo=True) == EXIT_STATUS_SUCCESS


def test_no_import_circle():
    graph = grimp.build_graph("ppf")
    circles = [
        (module, imported)
        for module in sorted(graph.modules)
        for imported in graph.find_modules_directly_imported_by(module)
        if graph.chain_exists(importer=imported, imported=module)
    ]
    assert circles == []


def test_gcs_and_sitl_know_the_autopilot_only_through_the_protocol():
    graph = grimp.build_graph("ppf")
    for side in ("ppf.gcs", "ppf.sitl"):
        for other in ("ppf.autopilot", "ppf.sitl", "ppf.gcs"):
            if other != side:
                assert not graph.chain_exists(importer=side, imported=other, as_packages=True), (side, other)
    assert not graph.chain_exists(importer="ppf.autopilot", imported="ppf.sitl", as_packages=True)
    assert not graph.chain_exists(importer="ppf.autopilot", imported="ppf.gcs", as_packages=True)
