"""dist/SmaFingerLoop.ssp through two SSP-capable tools from the package registries:
FMPy (schema validation and its SSP master) and libcosim (libcosimpy, the OSP engine)."""

import math
import types
import zipfile

import numpy as np
import pytest
from fmpy import extract
from fmpy.ssp.ssd import read_ssd, read_ssv
from fmpy.ssp.simulation import simulate_ssp

from fmu import DIST

SSP = DIST / "SmaFingerLoop.ssp"


def test_ssd_is_schema_valid_and_complete():
    ssd = read_ssd(str(SSP))  # validates against the SSP 1.0 schema
    names = sorted(c.name for c in ssd.system.elements)
    assert names == ["controller", "plant"]
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert pairs == {("plant", "theta", "controller", "theta_meas"), ("controller", "current", "plant", "current")}
    d = extract(str(SSP))
    for comp in ("plant", "controller"):
        ps = read_ssv(f"{d}/resources/{comp}.ssv")
        assert len(ps.parameters) > 10


def fmpy_parameter_set(d):
    """The component SSVs as one hierarchical set for FMPy's simulate_ssp. FMPy applies
    Boolean literals as `value != 0.0`, which makes "false" true, so convert them here."""
    params = []
    for comp in ("plant", "controller"):
        for p in read_ssv(f"{d}/resources/{comp}.ssv").parameters:
            v = {"true": True, "false": False}.get(p.value, p.value) if p.type == "Boolean" else p.value
            params.append(types.SimpleNamespace(name=f"{comp}.{p.name}", value=v))
    return types.SimpleNamespace(parameters=params)


def test_fmpy_ssp_master_tracks_the_set_point():
    d = extract(str(SSP))
    res = simulate_ssp(str(SSP), stop_time=20.0, step_size=0.005, parameter_set=fmpy_parameter_set(d))
    late = res[res["time"] >= 15.0]
    err = np.max(np.abs(np.degrees(late["plant.theta"]) - 20.0))
    assert err < 1.0, err


def test_libcosim_runs_the_ssp(tmp_path):
    # a plain import: a missing libcosimpy must fail the run, not skip this test
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    zipfile.ZipFile(SSP).extractall(tmp_path)
    ex = CosimExecution.from_ssp_file(ssp_path=str(tmp_path), step_size=5_000_000)  # ns
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    assert set(idx) == {"plant", "controller"}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    vp = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}
    assert ex.simulate_until(int(20e9))
    theta = math.degrees(obs.last_real_values(idx["plant"], [vp["theta"]])[0])
    assert abs(theta - 20.0) < 1.0, theta
