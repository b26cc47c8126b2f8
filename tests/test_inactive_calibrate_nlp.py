"""``damperlab calibrate`` and the direct search refuse a parameter the model does not
read (engine.params.inactive_paths) the way the study file does: one line naming the
parameter and the option, exit code 2, before anything is simulated."""

from __future__ import annotations

import numpy as np
import pytest
from test_inactive_params import STUDY

from engine.cli import main
from engine.errors import ParameterError
from engine.params import default_params


@pytest.fixture
def no_simulation(monkeypatch):
    """Every call of the simulation, recorded and refused."""
    import engine.simulate

    calls: list = []

    def simulate(*args, **kwargs):
        calls.append(args)
        raise RuntimeError("simulated")

    monkeypatch.setattr(engine.simulate, "simulate", simulate)
    return calls


def _psd_file(tmp_path):
    f = np.arange(1.0, 501.0)
    path = tmp_path / "measured_psd.csv"
    rows = "\n".join(f"{x:g},{1e-3 / (1 + x / 100):.6g}" for x in f)
    path.write_text("f,psd\n" + rows + "\n")
    return path


@pytest.mark.parametrize(
    ("sets", "param", "option"),
    [
        (["rig.topmount=zener"], "rig.k_topmount=1e6:2e6", "rig.topmount = 'zener'"),
        ([], "rig.tm_k_static=1e6:2e6", "rig.topmount = 'kelvin'"),
        ([], "fluid.ostwald=0.05:0.2", "fluid.gas_release = 'none'"),
    ],
    ids=["kelvin-under-zener", "zener-under-kelvin", "henry-without-release"],
)
def test_calibrate_refuses_an_unused_parameter_in_one_line(
    tmp_path, capsys, no_simulation, sets, param, option
):
    args = ["calibrate", "--measured", str(_psd_file(tmp_path)), "--param", param]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    path = param.split("=")[0]
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert f"calibrated parameter {path} is not used by the model" in err[0]
    assert option in err[0]
    assert no_simulation == []


def test_calibrate_still_starts_on_a_used_parameter(tmp_path, capsys, no_simulation):
    args = ["calibrate", "--measured", str(_psd_file(tmp_path)), "--param"]
    with pytest.raises(RuntimeError, match="simulated"):  # it got as far as simulating
        main([*args, "rig.tm_k_static=1e6:2e6", "--set", "rig.topmount=zener"])
    assert len(no_simulation) == 1


def test_the_direct_search_refuses_an_unused_factor(no_simulation):
    from engine.nlp import simulation_evaluator

    zener = default_params().with_values({"rig.topmount": "zener"})
    with pytest.raises(ParameterError) as e:
        simulation_evaluator(zener, {"Q1": "valves.piston_intake.Q1", "k": "rig.k_topmount"})
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("factor rig.k_topmount is not used by the model")
    assert "rig.topmount = 'zener'" in msg
    ev = simulation_evaluator(zener, {"k": "rig.tm_k_static"})  # the Zener mount's own
    with pytest.raises(RuntimeError, match="simulated"):
        ev({"k": 1.2e6})
    assert len(no_simulation) == 1


def test_optimize_refuses_an_unused_factor_in_one_line(tmp_path, capsys, no_simulation):
    bad = tmp_path / "bad.toml"
    bad.write_text(STUDY.format(factor="rig.c_topmount", low=100.0, high=200.0))
    assert main(["optimize", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rig.c_topmount is not used" in err[0] and "zener" in err[0]
    assert no_simulation == [] and not (tmp_path / "out").exists()
