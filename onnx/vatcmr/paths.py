"""Where the project's files live outside the clone: the cache directory
$VAT_CMR_CACHE (default ~/.cache/vat-cmr, as for the Rust side and the
scripts), and the VAT_CMR_* variables that move one part of it.
"""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """$VAT_CMR_CACHE, else ~/.cache/vat-cmr."""
    d = os.environ.get("VAT_CMR_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "vat-cmr"


def cache_path(var: str, sub: str) -> Path:
    """$var if set, else cache_dir() / sub."""
    v = os.environ.get(var)
    return Path(v) if v else cache_dir() / sub
