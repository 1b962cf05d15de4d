"""Fixtures for the reliability tests: the CLI, a packaged controller FMU unpacked once, and a
recording ctypes host (tests/fmi/fmi2_ctypes.py)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "fmi"))
