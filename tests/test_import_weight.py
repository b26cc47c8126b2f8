"""What a process loads for the analysis and the report of a stored study (issue 12: an
unchanged study costs about its start-up). Each check runs in a fresh interpreter, so
an import another test made cannot hide one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys
from engine.study.store import model_version, run_key
model_version()
run_key({"params": {}, "seed": 1})
import engine.report  # the report's module, without writing one
print(json.dumps(sorted(m for m in ("numba", "statsmodels", "openpyxl", "scipy.stats")
                        if m in sys.modules)))
"""


def test_model_version_and_report_module_load_no_numba_statsmodels_or_openpyxl() -> None:
    """The model version (in every run key a cold analysis computes) is a hash of files:
    computing it must not load numba (0.2-0.4 s); the report module loads neither
    statsmodels, scipy.stats nor openpyxl."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_the_numba_cache_folder_is_named_by_the_compiled_source_hash(monkeypatch) -> None:
    """The cache folder and the model version come from one hash of the compiled code's
    files: an edit of a solver file moves both together."""
    from engine.fingerprint import compiled_source_hash
    from engine.physics import _jit

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert _jit.cache_dir().name == compiled_source_hash()
    assert len(compiled_source_hash()) == 16
