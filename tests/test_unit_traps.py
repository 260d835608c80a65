"""A number typed in the unit people read, where the FMU asks for SI: a temperature in °C
given as kelvin (Ta = 22 runs a 22 K room, which "Ta below Mf" let through) and an angle
in degrees given as radians (theta0 = 40). Every temperature parameter has a physical
minimum of 173.15 K and every angle parameter a magnitude of at most 2π rad in the
modelDescription, so FMPy and every tool refuse such a value, and the FMU's message says
what was probably meant. Through FMPy's own simulate_fmu, the FMU C API, `smafmu run`'s
[start], `smafmu simulate --set` and `smafmu.simulate`."""

from __future__ import annotations

import subprocess

import pytest
from fmpy import read_model_description, simulate_fmu

import smafmu
from fmu import DIST, ERROR, PLANT, ROOT, Fmu

SMAFMU = ROOT / "target" / "release" / "smafmu"
LOOP = DIST / "SmaFingerLoop.ssp"
TEMPERATURES = ["Ta", "Ms", "Mf", "As", "Af", "T_limit"]


@pytest.mark.parametrize("path", [PLANT, DIST / "SmaWireActuator.fmu"], ids=["plant", "actuator"])
def test_every_temperature_parameter_has_a_physical_minimum(path):
    md = read_model_description(str(path))
    temps = [v for v in md.modelVariables if v.causality == "parameter" and v.unit == "K"]
    assert {v.name for v in temps} == set(TEMPERATURES)
    assert all(float(v.min) == 173.15 for v in temps), [(v.name, v.min) for v in temps]


def test_every_angle_parameter_is_at_most_a_turn():
    seen = 0
    for path in sorted(DIST.glob("*.fmu")):
        for v in read_model_description(str(path)).modelVariables:
            if v.causality != "parameter" or v.unit != "rad":
                continue
            if v.name.startswith("object") and "_angle_" in v.name:
                continue  # object geometry, not typed as a finger angle
            seen += 1
            assert (float(v.min), float(v.max)) == pytest.approx((-6.283185307179586, 6.283185307179586)), \
                (path.name, v.name)
    assert seen >= 30  # theta0, angle_offset, theta_close, press and the 30 posture targets


def test_the_fmu_refuses_22_kelvin_and_says_what_was_meant():
    inst = Fmu.get(PLANT).instance("trap")
    assert inst.raw_set_real("Ta", 22.0) == ERROR
    msg = inst.messages(ERROR)
    assert "Ta (vr 107) = 22 is below its minimum 173.15" in msg and "did you mean 22 degC (295.15 K)?" in msg, msg
    inst.free()
    inst = Fmu.get(PLANT).instance("trap-angle")
    assert inst.raw_set_real("theta0", 40.0) == ERROR
    assert "did you mean 40 deg (0.698132 rad)?" in inst.messages(ERROR), inst.messages()
    inst.free()


def test_fmpy_simulate_fmu_refuses_a_celsius_room():
    from fmpy.fmi1 import FMICallException
    said = []
    with pytest.raises(FMICallException, match="fmi2SetReal failed"):
        simulate_fmu(str(PLANT), stop_time=0.1, start_values={"Ta": 22.0},
                     logger=lambda *a: said.append(a[-1]) if a else None)
    text = " ".join(m.decode() if isinstance(m, bytes) else str(m) for m in said)
    assert "did you mean 22 degC (295.15 K)?" in text, said


def test_smafmu_run_start_and_simulate_set_refuse_it_with_the_hint(tmp_path):
    exp = tmp_path / "room.toml"
    exp.write_text((ROOT / "packaging/experiments/finger/exp_b.toml").read_text()
                   .replace("[[stimulus]]", '[start]\n"plant.Ta" = 22\n\n[[stimulus]]', 1))
    r = subprocess.run([SMAFMU, "run", exp, "--dist", DIST, "--out", tmp_path / "out", "--no-plots"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "did you mean 22 degC (295.15 K)?" in r.stderr, r.stderr
    r = subprocess.run([SMAFMU, "simulate", LOOP, "--stop", "0.1", "--set", "plant.Ta=22", "--out", tmp_path / "x.csv"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "did you mean 22 degC (295.15 K)?" in r.stderr, r.stderr
    # with its unit the same number is what was meant, and runs
    r = subprocess.run([SMAFMU, "simulate", LOOP, "--stop", "0.1", "--set", "plant.Ta=22 degC", "--out", tmp_path / "x.csv"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_python_package_refuses_it_with_the_hint():
    with pytest.raises(Exception, match=r"did you mean 22 degC \(295\.15 K\)\?"):
        smafmu.simulate(LOOP, 0.1, start_values={"plant.Ta": 22.0})
