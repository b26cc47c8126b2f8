"""The known functions of :mod:`_known_surfaces`, each evaluation ``SLOW_EVAL_S`` seconds
long (default 0.2 s): a writer that holds a study folder long enough for a second one to
meet it."""

from __future__ import annotations

import os
import time

import _known_surfaces as ks


def evaluate(params: dict, dyno: list) -> dict:
    """:func:`_known_surfaces.evaluate` after ``SLOW_EVAL_S`` seconds."""
    time.sleep(float(os.environ.get("SLOW_EVAL_S", "0.2")))
    return ks.evaluate(params, dyno)
