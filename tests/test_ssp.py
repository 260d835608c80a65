"""The shipped .ssp files through two SSP-capable tools from the package registries, FMPy
(its schema validation and its SSP master) and libcosim (libcosimpy, the OSP engine),
against `smafmu simulate`. Every FMU of these systems is sampled (no direct
feed-through), so every Jacobi master must give the same bits; where FMPy's SSP master
differs, the tests below show exactly why and by how much."""

import csv
import math
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy.ssp import simulation as fmpy_ssp
from fmpy.ssp.ssd import get_connections, read_ssd

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
SYSTEMS = ["SmaFingerLoop", "SmaFingerObservers", "SmaHand"]
FINGERS = ["thumb", "index", "middle", "ring", "little"]


def ssp(name):
    return DIST / f"{name}.ssp"


def system_parameters(path):
    """The system-level parameter set, read with FMPy's own API (what the README shows)."""
    return read_ssd(str(path)).system.parameterBindings[0].parameterValues[0]


def smafmu(path, stop, tmp, record, sets=()):
    out = tmp / f"{path.stem}.csv"
    args = [str(SMAFMU), "simulate", str(path), "--stop", str(stop), "--out", str(out)]
    for r in record:
        args += ["--record", r]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, capture_output=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


@pytest.mark.parametrize("name", SYSTEMS)
def test_ssd_is_schema_valid_and_tool_safe(name):
    s = read_ssd(str(ssp(name)))  # validates against the SSP 1.0 schema
    assert s.system.elements and s.system.connections
    ps = system_parameters(ssp(name))
    for p in ps.parameters:  # FMPy 0.3.32 reads the literal "false" as true: none is shipped
        assert not (p.type == "Boolean" and p.value == "false"), p.name
    connected = {(c.endElement, c.endConnector) for c in s.system.connections}
    for c in s.system.elements:
        for k in c.connectors:  # FMPy mis-wires a declared input without a connection
            if k.kind == "input":
                assert (c.name, k.name) in connected, (c.name, k.name)
    ssd = zipfile.ZipFile(ssp(name)).read("SystemStructure.ssd").decode()
    assert "osp:FixedStepAlgorithm" in ssd and 'baseStepSize="0.005"' in ssd


def test_hand_has_the_twelve_components_wired_as_specified():
    s = read_ssd(str(ssp("SmaHand")))
    names = {c.name for c in s.system.elements}
    assert names == {f"plant_{f}" for f in FINGERS} | {f"ctrl_{f}" for f in FINGERS} | {"command", "object"}
    pairs = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in s.system.connections}
    for i, f in enumerate(FINGERS, 1):
        p, c = f"plant_{f}", f"ctrl_{f}"
        for want in [(p, "theta", c, "theta_meas"), (p, "theta", "object", f"theta_{i}"), (p, "theta", "command", f"theta_{i}"),
                     (p, "omega", "object", f"omega_{i}"), (c, "current", p, "current"), ("object", f"tau_{i}", p, "tau_ext"),
                     ("object", f"contact_{i}", "command", f"contact_{i}"), ("command", f"theta_ref_{i}", c, "theta_ref")]:
            assert want in pairs, want
    assert len(pairs) == 40


def fmpy_run(path, stop, transfer_after_init=False):
    """FMPy's SSP master, as a user calls it (README). With transfer_after_init, the same
    master but with one hop of output-to-input transfer after initialization, the step
    FMPy 0.3.32 leaves out."""
    original = fmpy_ssp.instantiate_fmu
    instantiated = []

    def instantiate_and_settle(component, *args, **kwargs):
        original(component, *args, **kwargs)
        instantiated.append(component)
        system = component.parent
        if transfer_after_init and len(instantiated) == len(system.elements):
            for c in instantiated:
                for k in c.connectors:
                    if k.kind == "output":
                        k.value = fmpy_ssp.get_value(c, k.name)
            for a, b in get_connections(system):
                b.value = a.value

    fmpy_ssp.instantiate_fmu = instantiate_and_settle
    try:
        return fmpy_ssp.simulate_ssp(str(path), stop_time=stop, step_size=0.005,
                                     parameter_set=system_parameters(path))
    finally:
        fmpy_ssp.instantiate_fmu = original


def aligned(fmpy_res, col, n):
    """FMPy's row i holds the values after its step i, i.e. at sample i + 1."""
    return np.asarray(fmpy_res[col][:n], dtype=float)


def test_fmpy_ssp_master_runs_the_finger_loop_bit_for_bit(tmp_path):
    res = fmpy_run(ssp("SmaFingerLoop"), 20.0)
    ours = smafmu(ssp("SmaFingerLoop"), 20.0, tmp_path, ["plant.theta", "controller.current"])
    for col in ["plant.theta", "controller.current"]:
        a = ours[col][1:]
        b = aligned(res, col, len(a))
        assert len(b) == len(a) and np.array_equal(a, b), col
    assert abs(math.degrees(ours["plant.theta"][-1]) - 20.0) < 1.0  # the shipped set point holds


@pytest.mark.parametrize("posture,obj", [(3, 1)])
def test_fmpy_ssp_master_on_the_hand_differs_only_by_its_first_step(tmp_path, posture, obj):
    stop = 15.0
    record = [f"plant_{f}.theta" for f in FINGERS] + [f"ctrl_{f}.current" for f in FINGERS] + ["object.held"]
    ours = smafmu(ssp("SmaHand"), stop, tmp_path, record)
    n = len(ours["time"]) - 1
    plain = fmpy_run(ssp("SmaHand"), stop)
    settled = fmpy_run(ssp("SmaHand"), stop, transfer_after_init=True)
    worst = {}
    for f in FINGERS:
        col = f"plant_{f}.theta"
        a = ours[col][1:]
        # with the one transfer FMPy leaves out, its master gives our bits exactly
        assert np.array_equal(a, aligned(settled, col, n)), col
        # as shipped, FMPy steps the controllers once with theta_ref = 0 instead of the
        # command's 40 deg: a one-sample lag of every reference, which the loop carries
        d = np.abs(np.degrees(a) - np.degrees(aligned(plain, col, n)))
        worst[f] = float(d.max())
    print("FMPy simulate_ssp against smafmu simulate, SmaHand cylindrical grip, max |dtheta| per finger (deg):",
          {f: f"{v:.3g}" for f, v in worst.items()})
    assert all(0 < v < 1.0 for v in worst.values()), worst


def libcosim_run(path, stop, names, step_ns=5_000_000):
    """libcosim on the unmodified .ssp; the recorded Real values at samples 1..N."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(ssp_path=str(path), step_size=step_ns)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    refs = {}
    for name in names:
        comp, var = name.split(".", 1)
        vrs = {v.name.decode(): v.reference for v in ex.slave_variables(idx[comp])}
        refs[name] = (idx[comp], vrs[var])
        obs.start_time_series(idx[comp], vrs[var], CosimVariableType.REAL)
    n = int(round(stop * 1e9 / step_ns))
    assert ex.simulate_until(int(round(stop * 1e9)))
    out = {}
    for name, (s, vr) in refs.items():
        # from step 1: libcosimpy 0.0.6 drops the newest sample when asked from step 0
        _times, steps, vals = obs.time_series_real_samples(s, vr, from_step=1, sample_count=n)
        out[name] = (np.asarray(vals, dtype=float), np.asarray(steps))
    return out


@pytest.mark.parametrize("name,stop", [("SmaFingerLoop", 20.0), ("SmaHand", 15.0)])
def test_libcosim_runs_every_ssp_bit_for_bit(tmp_path, name, stop):
    if name == "SmaHand":
        record = [f"plant_{f}.theta" for f in FINGERS] + [f"object.tau_{i}" for i in range(1, 6)]
    else:
        record = ["plant.theta", "controller.current"]
    ours = smafmu(ssp(name), stop, tmp_path, record)
    theirs = libcosim_run(ssp(name), stop, record)
    for col in record:
        vals, steps = theirs[col]
        assert len(vals) == len(ours[col]) - 1 and steps[0] == 1, (col, len(vals), steps[:3])
        assert np.array_equal(ours[col][1:], vals), col


def with_linear_transformation(tmp_path, factor, offset):
    """SmaFingerLoop.ssp with the measurement connection scaled: theta_meas = f theta + o."""
    src = zipfile.ZipFile(ssp("SmaFingerLoop"))
    out = tmp_path / "ScaledLoop.ssp"
    with zipfile.ZipFile(out, "w") as z:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                old = 'endElement="controller" endConnector="theta_meas"/>'
                assert text.count(old) == 1, "the loop's measurement connection"
                text = text.replace(
                    old,
                    'endElement="controller" endConnector="theta_meas">'
                    f'<ssc:LinearTransformation factor="{factor!r}" offset="{offset!r}"/>'
                    "</ssd:Connection>",
                )
                data = text.encode()
            z.writestr(item, data)
    return out


def test_a_linear_transformation_gives_libcosims_bits(tmp_path):
    """libcosim reads ssc:LinearTransformation too: the same scaled loop, the same bits, and
    not the bits of the unscaled loop."""
    path = with_linear_transformation(tmp_path, 0.9, 0.001)
    record = ["plant.theta", "controller.current"]
    ours = smafmu(path, 10.0, tmp_path, record)
    theirs = libcosim_run(path, 10.0, record)
    for col in record:
        vals, steps = theirs[col]
        assert len(vals) == len(ours[col]) - 1 and steps[0] == 1, (col, len(vals), steps[:3])
        assert np.array_equal(ours[col][1:], vals), col
    plain = smafmu(ssp("SmaFingerLoop"), 10.0, tmp_path, record)
    # the scaled measurement reads 10 % low: the loop settles higher
    assert ours["plant.theta"][-1] > plain["plant.theta"][-1] + math.radians(1)
