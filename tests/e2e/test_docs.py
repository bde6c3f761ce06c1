"""The documentation site builds without a warning (a broken link or anchor, a page missing from the nav, an API
name mkdocstrings cannot find fails it), the plugin API page documents every name of ``exotask.api``, and every
config file and image a page names exists."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from tests.helpers import ROOT

pytestmark = pytest.mark.e2e

DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))


def test_the_site_builds_in_strict_mode(tmp_path):
    # mkdocs-material and mkdocstrings[python] are in the test extra (and the docs extra)
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # mkdocs-material's banner about its successor
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    assert (tmp_path / "site" / "reference" / "plugin-api" / "index.html").is_file()


def test_the_plugin_api_page_documents_every_public_name():
    import exotask.api as api

    page = (DOCS / "reference" / "plugin-api.md").read_text()
    documented = set(re.findall(r"^::: [\w.]+\.(\w+)$", page, re.M))
    aliases = {"read_csv_folder": "read_folder"}  # exotask.api's names whose attribute in their module differs
    missing = [name for name in api.__all__ if aliases.get(name, name) not in documented]
    assert not missing, f"docs/reference/plugin-api.md does not document {missing}"


def test_every_config_and_image_a_page_names_exists():
    for page in PAGES:
        text = page.read_text()
        for name in re.findall(r"--config[ =]((?:configs|results)/[\w./+-]+\.yaml)", text):
            assert (ROOT / name).is_file(), f"{page.relative_to(ROOT)} names {name}, which does not exist"
        for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
            assert (page.parent / image).resolve().is_file(), f"{page.relative_to(ROOT)} shows {image}, which is not there"
