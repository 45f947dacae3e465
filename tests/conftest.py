"""Fixtures shared across test folders (pytest runs with ``--import-mode=importlib``: a test module cannot
import a sibling, a conftest fixture reaches every test below this folder)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def run_comparison():
    """``(run_files, metric_rows)`` of tests/test_reproduce_jobs.py: one byte-for-byte comparison of two
    reproduce runs for every executor's test (local jobs, Ray, multi-node Ray)."""
    spec = importlib.util.spec_from_file_location(
        "_reproduce_jobs", Path(__file__).with_name("test_reproduce_jobs.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.run_files, module.metric_rows
