"""The run viewer: every figure of one simulation result, drawn with :mod:`engine.figures`.

Long records are thinned for drawing (every k-th sample, at most ``MAX_POINTS`` per
trace); the numbers shown (metrics) are the engine's, computed on the full record.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
import streamlit as st

from app import charts, services

MAX_POINTS = 6000


def _stride(n: int, limit: int = MAX_POINTS) -> int:
    return max(1, int(np.ceil(n / limit)))


def metrics_row(metrics: Mapping[str, Any], band: tuple[float, float]) -> None:
    """The headline metrics of a run as st.metric tiles."""
    c = st.columns(5)
    c[0].metric(
        f"Vibration level {band[0]:g}–{band[1]:g} Hz",
        f"{metrics.get('vibration_db', float('nan')):.2f} dB",
    )
    c[1].metric("Band peak at", f"{metrics.get('peak_hz', float('nan')):.0f} Hz")
    c[2].metric("Band RMS", f"{metrics.get('band_rms', float('nan')):.2f} m/s²")
    pmin = metrics.get("min_pressure_bar") or {}
    c[3].metric("Min p, rebound chamber", f"{pmin.get('rebound', float('nan')):.2f} bar")
    c[4].metric("Tracking RMS", f"{metrics.get('tracking_rms_mm', float('nan')):.3f} mm")


def show_result(result: Any, key: str, values: Mapping[str, float] | None = None) -> None:
    """Every view of one SimulationResult (``key`` makes the chart keys unique)."""
    from engine.figures import force_loops, psd_plot, time_series

    if not result.ok:
        st.error(
            f"This run failed: {result.message}. Try a less extreme setting, a longer "
            "duration or the reference solver."
        )
        return
    m = result.metrics
    band = tuple(m.get("band_hz", (100.0, 250.0)))
    metrics_row(m, band)
    k = _stride(result.t.size)
    t = result.t[::k]
    tabs = st.tabs(
        ["Displacement", "Chamber pressures", "Force loops", "Rod acceleration", "PSD", "Modes"]
    )
    with tabs[0]:
        fig = time_series(
            t,
            {
                "Displacement": (
                    {
                        "command": result["command"][::k] * 1e3,
                        "achieved (actuator)": result["x_actuator"][::k] * 1e3,
                    },
                    "mm",
                ),
                "Tracking error": (
                    (result["x_actuator"][::k] - result["command"][::k]) * 1e3,
                    "mm",
                ),
            },
            title="Command vs achieved actuator displacement",
        )
        charts.show(fig, width="stretch", key=f"{key}.disp")
        st.caption(f"Tracking error RMS {m.get('tracking_rms_mm', float('nan')):.3f} mm.")
    with tabs[1]:
        fig = time_series(
            t,
            {
                "Chamber pressure": (
                    {
                        "rebound": result["p_reb"][::k],
                        "compression": result["p_com"][::k],
                        "reserve": result["p_res"][::k],
                    },
                    "bar",
                )
            },
            title="Chamber pressures (absolute)",
            markers={"Chamber pressure": [(0.0, "cavitation limit: 0 bar absolute")]},
        )
        charts.show(fig, width="stretch", key=f"{key}.press")
        pmin = m.get("min_pressure_bar") or {}
        st.caption(
            "Lowest pressures: "
            + ", ".join(f"{c} {v:.2f} bar" for c, v in pmin.items())
            + ". A rebound chamber near 0 bar is starved by the intake valve: gas comes out "
            "of the emulsion and the force builds late."
        )
    with tabs[2]:
        c1, c2 = st.columns(2)
        x = result["displacement"][::k]
        v = result["velocity"][::k]
        f = result["force_damper"][::k]
        charts.show_in(
            c1,
            force_loops(x, {"damper force": f}, kind="displacement"),
            width="stretch",
            key=f"{key}.fx",
        )
        charts.show_in(
            c2,
            force_loops(v, {"damper force": f}, kind="velocity"),
            width="stretch",
            key=f"{key}.fv",
        )
    with tabs[3]:
        fig = time_series(
            t,
            {"Rod acceleration": (result["acc_rod"][::k], "m/s^2")},
            title="Piston-rod acceleration",
        )
        charts.show(fig, width="stretch", key=f"{key}.acc")
    with tabs[4]:
        spec = result.spectrum
        if spec is None:
            st.info("This run has no spectrum.")
        else:
            fig = psd_plot(
                spec.f,
                {"rod acceleration": spec.psd},
                band=band,
                peak={"rod acceleration": (m.get("peak_hz"), m.get("vibration_db"))},
            )
            charts.show(fig, width="stretch", key=f"{key}.psd")
    with tabs[5]:
        show_modes(values, key)


def show_modes(values: Mapping[str, float] | None, key: str) -> None:
    """The oscillatory modes of the model at a setting, as bars and a table."""
    from engine.figures import modes_bar

    with services.errors("Modes"):
        modes = services.oscillatory_modes(values)
        if not modes:
            st.info("No oscillatory mode at rest.")
            return
        frame = pd.DataFrame(modes)
        fig = modes_bar(frame["frequency_hz"], frame["damping_ratio"], list(frame["part"]))
        charts.show(fig, width="stretch", key=f"{key}.modes")
        st.dataframe(
            frame.rename(
                columns={
                    "frequency_hz": "Frequency [Hz]",
                    "damping_ratio": "Damping ratio [-]",
                    "part": "Dominant part",
                }
            ),
            hide_index=True,
            width="stretch",
        )
