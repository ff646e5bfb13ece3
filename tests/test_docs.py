"""The documentation holds together: every link in README.md and docs/*.md leads to a file (and
heading) in the repository, the generated pages match the code (``python -m ppf.docs``), the
README stays a five-minute read with the install and test commands .ci/run relies on, and the
README's MAVSDK example flies the real stack."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest
from fullstack import from_vehicle, running_stack

from ppf import docs
from ppf.protocol.modes import Mode, mode_of

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
PAGES = [README, *sorted(DOCS.glob("*.md"))]
# A five-minute read: about 1000 words of prose and one screen of examples. The README was
# 39 kB before its reference material moved into docs/.
README_MAX_BYTES = 8000
# .ci/run installs and tests exactly as the README's two set-up commands say.
INSTALL_AND_FLY = "python3 -m venv .venv && . .venv/bin/activate && pip install . && ppf fly"
INSTALL_AND_TEST = (
    'python3 -m venv .venv && . .venv/bin/activate && pip install ".[test]" && python -m pytest'
)

_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_DOCS_PATH = re.compile(r"\bdocs/[\w./-]+\.md\b")
_HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*$", re.M)


def _anchors(page: Path) -> set[str]:
    """The heading anchors GitHub makes for ``page``: lower case, punctuation dropped, spaces
    as hyphens, a repeated heading numbered from -1."""
    seen: dict[str, int] = {}
    anchors = set()
    for heading in _HEADING.findall(_FENCE.sub("", page.read_text(encoding="utf-8"))):
        text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).lower()
        slug = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN").replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def _broken_links(page: Path, root: Path = ROOT) -> list[str]:
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in _LINK.findall(_FENCE.sub("", text)):
        if re.match(r"[a-z]+:", target):
            continue  # https:, mailto:: not a file of ours
        path_part, _, fragment = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if not dest.is_file() or root not in dest.parents:
            broken.append(f"{page.name}: ({target}): no such file in the repository")
        elif fragment and dest.suffix == ".md" and fragment not in _anchors(dest):
            broken.append(f"{page.name}: ({target}): no heading #{fragment} in {dest.name}")
    for path in _DOCS_PATH.findall(text):
        if not (root / path).is_file():
            broken.append(f"{page.name}: {path}: no such file in the repository")
    return broken


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_and_docs_path_resolves(page):
    assert _broken_links(page) == []


def test_the_link_check_catches_a_missing_page_and_heading(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(
        "# Title\n\n[fine](#title) [gone](missing.md) [no such heading](#nowhere)\n"
        "See `docs/report.md`.\n[a web page](https://example.org/x.md)\n",
        encoding="utf-8",
    )
    assert _broken_links(page, root=tmp_path) == [
        "page.md: (missing.md): no such file in the repository",
        "page.md: (#nowhere): no heading #nowhere in page.md",
        "page.md: docs/report.md: no such file in the repository",
    ]


def test_readme_is_a_five_minute_read():
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, f"README.md is {size} bytes; move reference material into docs/"


def test_readme_keeps_the_commands_ci_runs():
    readme = README.read_text(encoding="utf-8")
    assert INSTALL_AND_FLY in readme and INSTALL_AND_TEST in readme
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert 'pip install --quiet ".[test]"' in ci and "\npython -m pytest\n" in ci


def test_generated_pages_match_the_code():
    assert docs.stale(DOCS) == [], "run: python -m ppf.docs"


def test_a_command_without_its_options_block_is_stale():
    with pytest.raises(docs.StaleDocs, match="no options block for"):
        docs.cli_markdown("# no blocks here\n")
    with pytest.raises(docs.StaleDocs, match="a block for no such command: fly-me"):
        page = (DOCS / "cli.md").read_text(encoding="utf-8")
        docs.cli_markdown(page + "<!-- options: fly-me -->\n<!-- /options -->\n")


def test_check_command_names_a_stale_page(tmp_path):
    copy = tmp_path / "docs"
    shutil.copytree(DOCS, copy)
    check = [sys.executable, "-m", "ppf.docs", "--check", "--docs", str(copy)]
    assert subprocess.run(check, capture_output=True, text=True, timeout=120).returncode == 0
    page = copy / "parameters.md"
    page.write_text(page.read_text(encoding="utf-8").replace("guidance length", "guidance"), encoding="utf-8")
    out = subprocess.run(check, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1
    assert out.stderr.strip() == f"{page}: stale; run python -m ppf.docs"


def test_readme_mavsdk_example_flies_the_stack(tmp_path):
    pytest.importorskip("mavsdk.asyncio")
    readme = README.read_text(encoding="utf-8")
    example = next(b for b in re.findall(r"^```python\n(.*?)^```", readme, re.M | re.S) if "mavsdk" in b)
    with running_stack(tmp_path, sitl_args=("--speedup", "4"), autopilot_args=("--wait-for-auto",)) as stack:
        code = example.replace("udpin://0.0.0.0:14550", f"udpin://127.0.0.1:{stack.gcs_port}")
        run = subprocess.run(
            [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=90
        )
        assert run.returncode == 0, run.stderr[-2000:]
        with stack.client() as gcs:
            gcs.connect()
            beat = gcs.wait_for(
                lambda m: from_vehicle("HEARTBEAT")(m) and mode_of(m.custom_mode) is Mode.AUTO,
                what="the mission flown after the README's MAVSDK example",
            )
    assert beat.base_mode & 128  # MAV_MODE_FLAG_SAFETY_ARMED: armed, flying the mission
