"""The version is written once (gaitdash.__version__) and read everywhere else."""

import importlib.metadata
import subprocess
import sys
from pathlib import Path

import gaitdash

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_metadata_reads_the_version_from_the_package():
    assert importlib.metadata.version("gaitdash") == gaitdash.__version__


def test_the_command_reports_it():
    out = subprocess.run(
        [sys.executable, "-m", "gaitdash.cli", "--version"],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert out.stdout.strip() == f"gaitdash {gaitdash.__version__}"


def test_the_changelog_has_a_section_for_it():
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"\n## {gaitdash.__version__} - " in changelog
    assert "\n## Unreleased\n" in changelog
