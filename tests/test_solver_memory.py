"""The fast solver keeps freed memory in the process (engine.solver.memory)."""

from __future__ import annotations

import resource
import sys

import numpy as np
import pytest

from engine.solver.memory import retain_freed_memory


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_freed_run_sized_block_is_reused_without_page_faults():
    """20 MB (the size of a 10 s run's states) written, freed and allocated again: the
    second block faults in almost none of its 4,900 pages."""
    assert retain_freed_memory()
    first = np.ones(2_500_000)
    del first
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    second = np.ones(2_500_000)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
    assert second.sum() == 2_500_000
    assert faults < 100
