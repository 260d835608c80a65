"""HandMechanics: the mechanics of a five-finger hand as a PythonFMU co-simulation slave.

The "foreign hand model" a user brings to the project's SmaWireActuator FMUs (docs/model-reference.md §8): five independent finger joints with the joint dynamics, return spring and added mass
of §1.4, the external torque port of §1.4 and, off by default, the finger-pad contact of
§3 evaluated inside the integrator. Wire force in, tendon motion out:

    J_i·θ̈_i = F_wire_i·r − τ_l(θ_i) − c_θ·θ̇_i + τ_ext_i (+ τ_contact_i)
    τ_l(θ)  = [(F_l0 + k_s·r_l·sin θ)·r_l + m_L·g·L_m]·cos θ,   J_i = J0_i + m_L·L_m²,  c_θ = c·r²

Sampled (§6): the outputs after a step are functions of the state at the end of that step
(no direct feed-through); the inputs are held over the step. Integration: classical RK4 with
n_sub·ceil(h / 5 ms) equal substeps, h / 5 ms snapped to an integer when within 1e-9 of one
(the rule of the project's plant), so every communication step size works.

FMU state: fmi2Get/SetFMUstate and their serialized form are supported; the state is the
value of every registered variable plus the internal joint state and the initialization flag
(`_get_fmu_state` / `_set_fmu_state` below), so a restored instance continues bit for bit.
"""

from __future__ import annotations

import hashlib
import math
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import (
    Boolean,
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
)
from pythonfmu import __version__ as PYTHONFMU_VERSION
from pythonfmu.enums import Fmi2Status

FINGERS = ("thumb", "index", "middle", "ring", "little")
N = len(FINGERS)
TS_REF = 0.005  # the 5 ms that n_sub refers to (§1.7)
J0_DEFAULT = (6.0e-5, 4.0e-5, 4.5e-5, 4.0e-5, 3.0e-5)  # §5


def _deg(x):
    return x * (math.pi / 180.0)


# §3: object code -> (radius ρ [m], per finger: distance D_i [m], angle φ_i [rad], can touch)
OBJECTS = {
    1: (0.0315, (0.060, 0.055, 0.055, 0.055, 0.055), tuple(map(_deg, (-10.0, -5.0, -5.0, -5.0, -5.0))),
        (True,) * N),
    2: (0.030, (0.060, 0.055, 0.055, 0.055, 0.055), tuple(map(_deg, (-10.0, -5.0, -5.0, -5.0, -5.0))),
        (True,) * N),
    3: (0.020, (0.045,) * N, tuple(map(_deg, (0.0, 5.0, 0.0, 0.0, 0.0))), (True, True, False, False, False)),
}
OBJECT_NAMES = {0: "none", 1: "cylinder (63 mm)", 2: "sphere (60 mm)", 3: "table-tennis ball (40 mm)"}

DEG_PER_RAD = 180.0 / math.pi
# name -> (SI base-unit exponents, display units as (name, factor)); the project's unit names
UNITS = {
    "rad": ({"rad": "1"}, (("deg", DEG_PER_RAD),)),
    "rad/s": ({"s": "-1", "rad": "1"}, (("deg/s", DEG_PER_RAD),)),
    "m": ({"m": "1"}, (("mm", 1e3),)),
    "m/s": ({"m": "1", "s": "-1"}, (("mm/s", 1e3),)),
    "m/s2": ({"m": "1", "s": "-2"}, ()),
    "kg": ({"kg": "1"}, (("g", 1e3),)),
    "kg.m2": ({"kg": "1", "m": "2"}, ()),
    "N": ({"kg": "1", "m": "1", "s": "-2"}, ()),
    "N/m": ({"kg": "1", "s": "-2"}, ()),
    "N.s/m": ({"kg": "1", "s": "-1"}, ()),
    "N.m": ({"kg": "1", "m": "2", "s": "-2"}, (("mN.m", 1e3),)),
    "N.m/rad": ({"kg": "1", "m": "2", "s": "-2", "rad": "-1"}, ()),
    "N.m.s/rad": ({"kg": "1", "m": "2", "s": "-1", "rad": "-1"}, ()),
}


class RealU(Real):
    """PythonFMU's Real with a unit (and display unit) on its <Real> element."""

    def __init__(self, name, unit=None, display_unit=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit
        self.display_unit = display_unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        real = node.find("Real")
        if self.unit is not None:
            real.set("unit", self.unit)
        if self.display_unit is not None:
            real.set("displayUnit", self.display_unit)
        return node


def source_guid() -> str:
    """The GUID: a hash of this file and of the PythonFMU version, so the same sources give
    the same modelDescription (PythonFMU's default is a random uuid1 per build)."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(PYTHONFMU_VERSION.encode())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=5)) + "}"


# Read once at import: PythonFMU keeps this module cached for the process, and an importer
# that loads the FMU a second time (FMPy's simulate_ssp does) has deleted the first
# extraction by then, so __file__ may no longer exist when the next instance is built.
GUID = source_guid()


PARAM = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
INPUT = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
OUTPUT = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
DISCRETE_OUT = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.discrete)


class HandMechanics(Fmi2Slave):
    author = "SMA finger FMU project (test side)"
    description = ("Five finger joints of docs/model-reference.md §1.4/§5 with return springs, external torque port and "
                   "optional §3 contact; wire force in, tendon motion out (for SmaWireActuator, §8)")
    version = "1.0"
    license = "Same as the project"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=TS_REF)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.guid = GUID
        reg = self.register_variable

        # --- inputs (held over the communication step) ---
        for i in range(1, N + 1):
            setattr(self, f"F_wire_{i}", 0.0)
            reg(RealU(f"F_wire_{i}", unit="N", description=f"Wire force on the {FINGERS[i - 1]} tendon (>= 0)",
                      **INPUT))
        for i in range(1, N + 1):
            setattr(self, f"tau_ext_{i}", 0.0)
            reg(RealU(f"tau_ext_{i}", unit="N.m", display_unit="mN.m",
                      description=f"External torque on the {FINGERS[i - 1]} joint, + = flexion", **INPUT))
        self.object = 0
        reg(Integer("object", description="Presented object for internal_contact: 0 none, 1 cylinder, 2 sphere, "
                                          "3 ball (§3)", causality=Fmi2Causality.input,
                    variability=Fmi2Variability.discrete))

        # --- parameters (fixed: read at fmi2ExitInitializationMode) ---
        geometry = (
            ("r", 0.015, "m", "Wire pulley radius"),
            ("r_l", 0.010, "m", "Return-spring lever arm"),
            ("F_l0", 0.90, "N", "Spring preload at theta = 0"),
            ("k_s", 200.0, "N/m", "Spring stiffness"),
            ("c", 128.0, "N.s/m", "Tendon damper; c_theta = c*r^2"),
            ("L_m", 0.015, "m", "Lever arm of the added fingertip mass"),
            ("g", 9.81, "m/s2", "Gravity"),
        )
        for name, value, unit, desc in geometry:
            setattr(self, name, value)
            reg(RealU(name, unit=unit, description=desc, **PARAM))
        for i in range(1, N + 1):
            setattr(self, f"J0_{i}", J0_DEFAULT[i - 1])
            reg(RealU(f"J0_{i}", unit="kg.m2", description=f"Inertia of the {FINGERS[i - 1]} (§5)", **PARAM))
        for i in range(1, N + 1):
            setattr(self, f"load_mass_{i}", 0.0)
            reg(RealU(f"load_mass_{i}", unit="kg", display_unit="g",
                      description=f"Added fingertip mass of the {FINGERS[i - 1]}", **PARAM))
        for i in range(1, N + 1):
            setattr(self, f"theta0_{i}", 0.0)
            reg(RealU(f"theta0_{i}", unit="rad", display_unit="deg",
                      description=f"Initial angle of the {FINGERS[i - 1]} (at rest)", **PARAM))
        self.n_sub = 5
        reg(Integer("n_sub", description="RK4 substeps per 5 ms of communication step", **PARAM))
        self.internal_contact = False
        reg(Boolean("internal_contact", description="Apply the §3 contact of input `object` inside the "
                                                    "integrator (added to tau_ext)", **PARAM))
        contact = (
            ("k_c", 0.05, "N.m/rad", "Contact stiffness of the finger pad"),
            ("c_c", 1.0e-3, "N.m.s/rad", "Contact damping of the finger pad"),
            ("radius_scale", 1.0, None, "Object radius scale s_rho"),
            ("distance_scale", 1.0, None, "Object distance scale s_D"),
            ("angle_offset", 0.0, "rad", "Object angle offset (all fingers)"),
        )
        for name, value, unit, desc in contact:
            setattr(self, name, value)
            reg(RealU(name, unit=unit, display_unit="deg" if unit == "rad" else None, description=desc, **PARAM))

        # --- outputs (from the state at the end of the step) ---
        for kind, unit, disp, desc in (
            ("x_tendon", "m", "mm", "Tendon shortening r*theta"),
            ("v_tendon", "m/s", "mm/s", "Tendon rate r*omega"),
            ("theta", "rad", "deg", "Joint angle"),
            ("omega", "rad/s", "deg/s", "Joint rate"),
            ("tau_contact", "N.m", "mN.m", "Internal contact torque at the end of the step (0 when off)"),
        ):
            for i in range(1, N + 1):
                setattr(self, f"{kind}_{i}", 0.0)
                reg(RealU(f"{kind}_{i}", unit=unit, display_unit=disp,
                          description=f"{desc}, {FINGERS[i - 1]}", **OUTPUT))
        for i in range(1, N + 1):
            setattr(self, f"contact_{i}", False)
            reg(Boolean(f"contact_{i}", description=f"Internal contact of the {FINGERS[i - 1]} "
                                                    "(false when off)", **DISCRETE_OUT))

        self._initialized = False
        self._th = [0.0] * N
        self._om = [0.0] * N
        self._derive()
        self._publish()

    # ------------------------------------------------------------------ model
    def _check(self):
        bad = []
        for name in ("r", "r_l", "c", "L_m"):
            if not getattr(self, name) > 0.0:
                bad.append(f"{name} = {getattr(self, name)} must be > 0")
        for name in ("F_l0", "k_s", "g", "k_c", "c_c", "radius_scale", "distance_scale"):
            if not getattr(self, name) >= 0.0:
                bad.append(f"{name} = {getattr(self, name)} must be >= 0")
        for i in range(1, N + 1):
            if not getattr(self, f"J0_{i}") > 0.0:
                bad.append(f"J0_{i} = {getattr(self, f'J0_{i}')} must be > 0")
            if not getattr(self, f"load_mass_{i}") >= 0.0:
                bad.append(f"load_mass_{i} = {getattr(self, f'load_mass_{i}')} must be >= 0")
            if not math.isfinite(getattr(self, f"theta0_{i}")):
                bad.append(f"theta0_{i} must be finite")
        if not int(self.n_sub) >= 1:
            bad.append(f"n_sub = {self.n_sub} must be >= 1")
        if not bad:
            for code, (rho, dist, _, touch) in OBJECTS.items():
                for i in range(N):
                    if touch[i] and not rho * self.radius_scale < dist[i] * self.distance_scale:
                        bad.append(f"object {code}, finger {i + 1}: radius must be smaller than the distance")
        return bad

    def _derive(self):
        """Constants of the right-hand side, from the (fixed) parameters."""
        self._c_theta = self.c * self.r * self.r
        self._m = [getattr(self, f"load_mass_{i}") for i in range(1, N + 1)]
        self._j = [getattr(self, f"J0_{i}") + self._m[i - 1] * self.L_m * self.L_m for i in range(1, N + 1)]
        self._mgl = [m * self.g * self.L_m for m in self._m]
        # contact angles θc_i = (φ_i + Δφ) + asin(ρ·s_ρ / (D_i·s_D)); +inf where a finger cannot touch
        self._theta_c = {0: (math.inf,) * N}
        for code, (rho, dist, ang, touch) in OBJECTS.items():
            tc = []
            for i in range(N):
                if touch[i]:
                    tc.append((ang[i] + self.angle_offset) + math.asin((rho * self.radius_scale)
                                                                       / (dist[i] * self.distance_scale)))
                else:
                    tc.append(math.inf)
            self._theta_c[code] = tuple(tc)

    def _contact_torque(self, theta, omega, theta_c):
        pen = theta - theta_c
        if pen > 0.0:
            return min(-(self.k_c * pen + self.c_c * omega), 0.0)
        return 0.0

    def _publish(self):
        """Outputs from the state (sampled: no direct feed-through)."""
        on = bool(self.internal_contact)
        tcs = self._theta_c.get(int(self.object), self._theta_c[0]) if on else self._theta_c[0]
        r = self.r
        for i in range(N):
            th, om = self._th[i], self._om[i]
            k = i + 1
            setattr(self, f"x_tendon_{k}", r * th)
            setattr(self, f"v_tendon_{k}", r * om)
            setattr(self, f"theta_{k}", th)
            setattr(self, f"omega_{k}", om)
            setattr(self, f"tau_contact_{k}", self._contact_torque(th, om, tcs[i]))
            setattr(self, f"contact_{k}", th - tcs[i] > 0.0)

    @staticmethod
    def substeps(h, n_sub):
        """n_sub per 5 ms, rounded up; h / 5 ms snapped when within 1e-9 (relative) of an integer."""
        per = h / TS_REF
        whole = round(per)
        m = whole if abs(per - whole) <= 1e-9 * max(per, 1.0) else math.ceil(per)
        return max(int(m), 1) * int(n_sub)

    def _advance(self, h):
        on = bool(self.internal_contact)
        code = int(self.object)
        tcs = self._theta_c[code] if on else None
        n = self.substeps(h, self.n_sub)
        hs = h / n
        hh = hs / 2.0
        h6 = hs / 6.0
        r, r_l, f_l0, k_s = self.r, self.r_l, self.F_l0, self.k_s
        ksrl = k_s * r_l
        c_theta = self._c_theta
        k_c, c_c = self.k_c, self.c_c
        sin, cos = math.sin, math.cos
        for i in range(N):
            k = i + 1
            tau_w = getattr(self, f"F_wire_{k}") * r
            tau_e = getattr(self, f"tau_ext_{k}")
            mgl = self._mgl[i]
            j = self._j[i]
            tc = tcs[i] if on else math.inf

            def acc(th, om):
                tau_l = ((f_l0 + ksrl * sin(th)) * r_l + mgl) * cos(th)
                pen = th - tc
                if pen > 0.0:
                    tau = tau_e + min(-(k_c * pen + c_c * om), 0.0)
                else:
                    tau = tau_e
                return (tau_w - tau_l - c_theta * om + tau) / j

            th, om = self._th[i], self._om[i]
            for _ in range(n):
                a1 = acc(th, om)
                t2, o2 = th + hh * om, om + hh * a1
                a2 = acc(t2, o2)
                t3, o3 = th + hh * o2, om + hh * a2
                a3 = acc(t3, o3)
                t4, o4 = th + hs * o3, om + hs * a3
                a4 = acc(t4, o4)
                th = th + h6 * (om + 2.0 * o2 + 2.0 * o3 + o4)
                om = om + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            self._th[i], self._om[i] = th, om

    # ------------------------------------------------------------------ FMI
    def exit_initialization_mode(self):
        bad = self._check()
        if bad:
            for msg in bad:
                self.log(f"HandMechanics: invalid parameter: {msg}", status=Fmi2Status.error)
            raise ValueError("; ".join(bad))
        self._derive()
        self._th = [float(getattr(self, f"theta0_{i}")) for i in range(1, N + 1)]
        self._om = [0.0] * N
        self._initialized = True
        self._publish()

    def do_step(self, current_time, step_size):
        if not self._initialized:
            self.log("HandMechanics: doStep before fmi2ExitInitializationMode", status=Fmi2Status.error)
            return False
        if int(self.object) not in self._theta_c:
            self.log(f"HandMechanics: object = {self.object} is not a code of §3 (0..3)", status=Fmi2Status.error)
            return False
        if not (step_size > 0.0 and math.isfinite(step_size)):
            self.log(f"HandMechanics: step size {step_size} must be > 0", status=Fmi2Status.error)
            return False
        self._advance(step_size)
        self._publish()
        return True

    # FMU state: registered variables plus the internal state, all plain floats/ints/bools
    # (immutable copies, so a saved state is never changed by later steps; JSON keeps
    # Python floats exact, so the serialized form restores bit for bit too).
    def _get_fmu_state(self):
        state = {v.name: v.getter() for v in self.vars.values()}
        state["_internal"] = {"initialized": self._initialized, "theta": list(self._th), "omega": list(self._om)}
        return state

    def _set_fmu_state(self, state):
        names = {v.name for v in self.vars.values()}
        for name, value in state.items():
            if name in names:
                setattr(self, name, value)
        internal = state["_internal"]
        self._derive()
        self._initialized = bool(internal["initialized"])
        self._th = [float(x) for x in internal["theta"]]
        self._om = [float(x) for x in internal["omega"]]
        self._publish()

    # modelDescription: units, the §6 "no direct feed-through" dependencies, the
    # InitialUnknowns PythonFMU leaves out, and no build time (reproducible builds).
    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        root.attrib.pop("generationDateAndTime", None)
        used = []
        for v in self.vars.values():
            u = getattr(v, "unit", None)
            if u is not None and u not in used:
                used.append(u)
        units = Element("UnitDefinitions")
        for name in sorted(used, key=list(UNITS).index):
            base, displays = UNITS[name]
            unit = SubElement(units, "Unit", {"name": name})
            SubElement(unit, "BaseUnit", dict(base))
            for dname, factor in displays:
                SubElement(unit, "DisplayUnit", {"name": dname, "factor": f"{factor:.17g}"})
        cs = list(root).index(root.find("CoSimulation"))
        root.insert(cs + 1, units)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for unknown in outputs.findall("Unknown"):
            unknown.set("dependencies", "")  # sampled: outputs depend on no input
            SubElement(initial, "Unknown", {"index": unknown.get("index")})
        return root

