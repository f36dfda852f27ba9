r"""Records from an independent flight simulator (JSBSim) with the two-state truth they hold.

Issue 11's check of honest uncertainty: records the package did not simulate
itself. JSBSim (``pip install jsbsim``, 1.3.3) flies its own aircraft (the
Cessna 172P, a light single, and the Cessna 310, a light twin) with its own
aerodynamic tables, its own six-degree-of-freedom equations, propeller, phugoid
and, optionally, its own Dryden turbulence (``atmosphere/turb-type`` 3, the
"Milspec" form of MIL-F-8785C with the probability-of-exceedance severities
of its Figure 7: 3 light (1e-2), 4 moderate (1e-3), 6 severe (1e-5); linear and
angular gusts).

Each record: JSBSim's trim in level flight, then a 3-2-1-1 or doublet on the
elevator command, the other controls held; the command is updated at the
record's 50 Hz and held between samples (the simulation runs at 400 Hz), so
the measured elevator leads the aerodynamic one by half a sample as in every
data system. Channels, in the project's CSV + TOML format:

* ``elevator`` = ``fcs/elevator-pos-rad`` (JSBSim: positive trailing edge down,
  its Cm_delta_e < 0; the project's sign);
* ``alpha`` = ``aero/alpha-rad`` (relative to the air, the vane's angle);
* ``q`` = ``velocities/q-rad_sec`` (inertial, the gyro's rate);
* ``az`` = ``forces/fbz-total-lbs`` / mass: the specific force at the CG on the
  body z axis (positive down, -g in level flight), not the pilot's;
* ``airspeed``, ``density``, ``theta``.

Every channel is read after the first simulation step of its sample, when
they all belong to the same instant: JSBSim 1.3 runs ``FGPropagate`` first in
each step (it integrates with the derivatives of the step before), then the FCS,
the auxiliary quantities (alpha, airspeed) and the forces of the new state.
(Until 2026-12-17 q and theta were read before that step, 2.5 ms earlier than
alpha and az: an unintended inter-channel skew of one simulation step.) The
elevator set at a sample acts on the state from that instant for one sample
period: a zero-order hold, half a sample (10 ms) behind the sampled value.
White Gaussian sensor noise of realistic levels (:data:`NOISE`) is added to
alpha, q, az, the elevator, the airspeed and theta.

The two-state truth a quasi-steady model can see
-------------------------------------------------
With :math:`h = c/2U`, the normal-force equation of the aircraft,
:math:`mU(\dot\alpha - q) = F_n` with
:math:`F_n = -\bar q S (C_{L_\alpha}\alpha + C_{L_q} h q + C_{L_{\dot\alpha}} h
\dot\alpha + C_{L_{\delta_e}}\delta_e)`, is solved for :math:`\dot\alpha`
(:math:`D = 1 + k_Z h C_{L_{\dot\alpha}}`, :math:`k_Z = \rho U S/2m`):

.. math::

    C_{L_\alpha}' = C_{L_\alpha}/D, \quad
    C_{L_{\delta_e}}' = C_{L_{\delta_e}}/D, \quad
    1 + Z_q' = (1 - k_Z h C_{L_q})/D,\ C_{L_q}' = -Z_q'/(k_Z h),

and substituted into the moment equation
:math:`I_y\dot q = \bar q S c (C_{m_\alpha}\alpha + C_{m_q} h q +
C_{m_{\dot\alpha}} h\dot\alpha + C_{m_{\delta_e}}\delta_e)`:

.. math::

    C_{m_\alpha}' = C_{m_\alpha} + h C_{m_{\dot\alpha}} Z_\alpha', \quad
    C_{m_q}' = C_{m_q} + C_{m_{\dot\alpha}} (1 + Z_q'), \quad
    C_{m_{\delta_e}}' = C_{m_{\delta_e}} + h C_{m_{\dot\alpha}} Z_{\delta_e}',

(:math:`Z_\alpha' = -k_Z C_{L_\alpha}'`, :math:`Z_{\delta_e}' = -k_Z
C_{L_{\delta_e}}'`), i.e. :math:`M_q' = M_q + M_{\dot\alpha}(1 + Z_q)/(1 -
Z_{\dot\alpha})` in dimensional terms. This is the truth written into each
record (the sidecar's ``[truth]``).

The unfolded derivatives come from three independent routes:

1. **tables**: this file evaluates the aircraft's XML functions itself
   (:class:`XmlAero`, products of properties, constants and 1-D/2-D tables)
   at the trim point and differentiates them: lift, drag and pitching moment
   about the aerodynamic reference point, moved to the CG with the
   body-axis lever arm; the normal force of the alpha equation is lift plus
   thrust times sin(alpha) (:math:`F_n = Z\cos\alpha - X\sin\alpha`);
2. **linearisation**: JSBSim's own ``FGLinearization`` (its finite
   differences of the state derivative at the trim point, alpha and q rows,
   elevator command column scaled by the FCS gain);
3. **outputs** (:func:`outputs_truth`): neither the XML reading nor the
   linearisation. The record's maneuver is flown calm and noise-free and, at
   every 400 Hz step, what JSBSim itself computed is read: the aerodynamic
   pitching moment about the CG after its own transfer from the reference
   point (``moments/m-aero-lbsft``), the aerodynamic and engine forces, and
   alpha, alpha-dot, q, the elevator, V and q-bar of that step. Least squares
   over the maneuver of ``m/(qbar S c)`` and of the normal force
   ``-(F_z cos(alpha) - F_x sin(alpha))/(qbar S)`` on ``1, alpha, h q,
   h alpha-dot, delta_e`` (``h = c/2V`` of the step) gives the unfolded
   derivatives, folded as above. It also checks the pitch inertia
   (``m_total = I_y qdot`` over the maneuver). The folded values are what
   matters: alpha-dot is nearly a combination of the other regressors along
   one maneuver, so the unfolded alpha-dot derivatives are poorly separated
   (c172p Cm_alpha_dot -15 against the table's -7.3, folded Cm within 1.5 %).

``tests/test_jsbsim.py`` holds the three within a stated tolerance.

Run ``python benchmarks/jsbsim_records.py OUTDIR`` to write the records and a
``truths.json``; ``--measure`` fits each with the package and prints the misses
(the "before" numbers of issue 11 in benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from downwash.aircraft import Aircraft, FlightCondition
from downwash.diagnose import diagnose
from downwash.estimation import fit
from downwash.models import build_model
from downwash.records import Record, read_record, write_record
from downwash.records.inputs import make_input
from downwash.spectra import record_spectrum

FT = 0.3048  # [m]
LBF = 4.4482216152605  # [N]
SLUG = LBF / FT  # [kg]
SLUG_FT3 = SLUG / FT**3  # [kg/m^3]
G0 = 9.80665  # [m/s^2]

SAMPLE_RATE = 50.0  # [Hz]
SUBSTEPS = 8  # simulation steps per sample (400 Hz)
NOISE = {"alpha": np.deg2rad(0.1), "q": np.deg2rad(0.2), "az": 0.05,
         "elevator": np.deg2rad(0.02), "airspeed": 0.1, "theta": np.deg2rad(0.1)}
"""Sensor noise standard deviations [rad, rad/s, m/s^2, rad, m/s, rad] (the package's
``realistic+elevator`` levels: vane, rate gyro, accelerometer, position transducer, and
its ``REALISTIC_SPEED_NOISE`` for airspeed and attitude). Until 2026-12-24 (stop 34) the
airspeed and theta channels were recorded without noise: a perfect attitude the
four-state fits weighted as if its structural residual were sensor noise (on the calm
172P 3-2-1-1 a five-output fit's Cm_delta_e se was 0.0095 with them noise-free, is
0.0157 with this noise, 0.0177 on alpha, q and az alone). They are drawn after the
others, so the other channels' noise is what it was."""

TURBULENCE = {"none": 0, "light": 3, "moderate": 4, "severe": 6}
"""Milspec probability-of-exceedance index of each severity (MIL-F-8785C Fig. 7)."""

PARAMS = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_q", "Cm_delta_e")


@dataclass(frozen=True)
class Flight:
    """One aircraft's trim condition and maneuver size."""

    model: str
    kind: str  # "light" or "twin"
    altitude_ft: float
    speed_kts: float  # true airspeed
    amplitude_rad: float  # elevator input amplitude


AIRCRAFT = {
    "c172p": Flight("c172p", "light", 4000.0, 100.0, np.deg2rad(1.5)),
    "c310": Flight("c310", "twin", 8000.0, 170.0, np.deg2rad(1.0)),
}


# --------------------------------------------------------------------------- JSBSim


def _jsbsim():
    import jsbsim  # optional: only this benchmark and its live test need it

    return jsbsim


def trimmed(flight: Flight, *, seed: int = 0):
    """A JSBSim FGFDMExec trimmed in level flight, engines running, no turbulence."""
    jsbsim = _jsbsim()
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model(flight.model)
    fdm.set_dt(1.0 / (SAMPLE_RATE * SUBSTEPS))
    fdm["simulation/randomseed"] = int(seed)
    fdm["ic/h-sl-ft"] = flight.altitude_ft
    fdm["ic/vt-kts"] = flight.speed_kts
    fdm["ic/gamma-deg"] = 0.0
    fdm["ic/psi-true-deg"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    if fdm.get_property_manager().hasNode("gear/gear-cmd-norm"):
        fdm["gear/gear-cmd-norm"] = 0.0  # retractable gear up (the twin)
    fdm["simulation/do_simple_trim"] = 1
    return fdm


def set_turbulence(fdm, turbulence: str) -> None:
    """Switch on JSBSim's Milspec Dryden turbulence (after trim and linearisation:
    JSBSim's linearisation does not converge with turbulence on)."""
    if turbulence != "none":
        fdm["atmosphere/turb-type"] = 3  # Milspec (Dryden, MIL-F-8785C)
        fdm["atmosphere/turbulence/milspec/severity"] = TURBULENCE[turbulence]
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = 15.0 * 1852 / 3600 / FT


def aircraft_of(fdm, flight: Flight) -> tuple[Aircraft, FlightCondition]:
    """The package's aircraft and flight condition from JSBSim's trimmed model (SI)."""
    aircraft = Aircraft(
        name=f"JSBSim {flight.model}",
        mass=fdm["inertia/mass-slugs"] * SLUG,
        pitch_inertia=fdm["inertia/iyy-slugs_ft2"] * SLUG * FT**2,
        wing_area=fdm["metrics/Sw-sqft"] * FT**2,
        wing_chord=fdm["metrics/cbarw-ft"] * FT,
        tail_arm=(fdm["metrics/lh-ft"] * FT) or None,
    )
    condition = FlightCondition(airspeed=fdm["velocities/vt-fps"] * FT,
                                density=fdm["atmosphere/rho-slugs_ft3"] * SLUG_FT3)
    return aircraft, condition


def elevator_gain(flight: Flight, fdm) -> float:
    """d(fcs/elevator-pos-rad)/d(fcs/elevator-cmd-norm) at trim [rad] (JSBSim's FCS)."""
    jsbsim = _jsbsim()
    probe = jsbsim.FGFDMExec(None)
    probe.set_debug_level(0)
    probe.load_model(flight.model)
    probe["fcs/pitch-trim-cmd-norm"] = fdm["fcs/pitch-trim-cmd-norm"]
    values = []
    for step in (-1e-3, 1e-3):
        probe["fcs/elevator-cmd-norm"] = fdm["fcs/elevator-cmd-norm"] + step
        probe.run_ic()
        values.append(probe["fcs/elevator-pos-rad"])
    return (values[1] - values[0]) / 2e-3


def fly(fdm, command: np.ndarray, gain: float,
        skew: Mapping[str, int] | None = None) -> dict[str, np.ndarray]:
    """Fly the elevator command increments (rad, one per sample, held); return the channels.

    Every channel is read after the sample's first step (module docstring): the
    propagated state (q, theta) and what JSBSim computed from it (alpha, forces,
    airspeed, the elevator just set) then belong to the same instant. ``skew``
    (channel -> simulation steps, :data:`SUBSTEPS` a sample) records a channel
    late (positive: the value of that many 400 Hz steps before) or early: a
    data system's inter-channel skew, in multiples of 2.5 ms.
    """
    n = command.size
    names = ("elevator", "alpha", "q", "az", "airspeed", "density", "theta")
    fine = {k: np.empty(n * SUBSTEPS) for k in names}
    cmd0 = fdm["fcs/elevator-cmd-norm"]
    mass = fdm["inertia/mass-slugs"] * SLUG
    for k in range(n):
        fdm["fcs/elevator-cmd-norm"] = cmd0 + command[k] / gain
        for step in range(SUBSTEPS):
            fdm.run()
            i = k * SUBSTEPS + step
            fine["q"][i] = fdm["velocities/q-rad_sec"]
            fine["theta"][i] = fdm["attitude/theta-rad"]
            fine["elevator"][i] = fdm["fcs/elevator-pos-rad"]
            fine["alpha"][i] = fdm["aero/alpha-rad"]
            fine["az"][i] = fdm["forces/fbz-total-lbs"] * LBF / mass
            fine["airspeed"][i] = fdm["velocities/vt-fps"] * FT
            fine["density"][i] = fdm["atmosphere/rho-slugs_ft3"] * SLUG_FT3
    index = np.arange(n) * SUBSTEPS
    return {c: fine[c][np.clip(index - int((skew or {}).get(c, 0)), 0, n * SUBSTEPS - 1)]
            for c in names}


# --------------------------------------------------------------------------- XML tables


class XmlAero:
    """The aircraft's aerodynamic functions, evaluated by this file from its XML.

    Supports what the two aircraft use: ``product``, ``sum``, ``difference``,
    ``value``, ``property`` and 1-D / 2-D ``table`` (linear interpolation,
    clamped at the ends). Properties are looked up in the mapping given to
    :meth:`axis`.
    """

    def __init__(self, path: Path):
        root = ET.parse(path).getroot()
        self.aero = root.find("aerodynamics")
        self.functions = {f.get("name"): f for f in self.aero.iter("function")}

    def axis(self, name: str, props: Mapping[str, float]) -> float:
        """Sum of the axis's functions (per qbar S, times c for moments when props say so)."""
        node = self.aero.find(f"axis[@name='{name}']")
        return sum(self._function(f, props) for f in node.findall("function"))

    def _function(self, node, props):
        (child,) = [c for c in node if c.tag != "description"]
        return self._eval(child, props)

    def _eval(self, node, props) -> float:
        tag = node.tag
        if tag == "value":
            return float(node.text)
        if tag == "property":
            return self._property(node.text.strip(), props)
        if tag == "product":
            return math.prod(self._eval(c, props) for c in node if c.tag != "description")
        if tag == "sum":
            return sum(self._eval(c, props) for c in node)
        if tag == "difference":
            first, *rest = list(node)
            return self._eval(first, props) - sum(self._eval(c, props) for c in rest)
        if tag == "table":
            return self._table(node, props)
        raise ValueError(f"unsupported function element <{tag}>")

    def _property(self, name, props):
        if name in props:
            return props[name]
        if name in self.functions:
            return self._function(self.functions[name], props)
        raise KeyError(f"property {name} not given")

    def _table(self, node, props) -> float:
        keys = node.findall("independentVar")
        rows = [[float(v) for v in line.split()]
                for line in node.find("tableData").text.strip().splitlines() if line.strip()]
        if len(keys) == 1:
            x = self._property(keys[0].text.strip(), props)
            data = np.array(rows)
            return float(np.interp(x, data[:, 0], data[:, 1]))
        lookup = {k.get("lookup", "row"): k.text.strip() for k in keys}
        columns = np.array(rows[0])
        body = np.array(rows[1:])
        r = self._property(lookup["row"], props)
        c = self._property(lookup["column"], props)
        along = np.array([np.interp(c, columns, line[1:]) for line in body])
        return float(np.interp(r, body[:, 0], along))


def _trim_props(fdm) -> dict[str, float]:
    """Property values at trim the XML functions read (qbar and area set to 1)."""
    qbar = fdm["aero/qbar-psf"]
    props = {
        "aero/qbar-psf": 1.0, "metrics/Sw-sqft": 1.0, "metrics/cbarw-ft": 1.0,
        "metrics/bw-ft": 1.0, "aero/alpha-rad": fdm["aero/alpha-rad"],
        "aero/beta-rad": 0.0, "aero/mag-beta-rad": 0.0, "aero/ci2vel": 1.0,
        "aero/bi2vel": 1.0, "velocities/q-aero-rad_sec": 0.0,
        "velocities/p-aero-rad_sec": 0.0, "velocities/r-aero-rad_sec": 0.0,
        "aero/alphadot-rad_sec": 0.0, "fcs/elevator-pos-rad": fdm["fcs/elevator-pos-rad"],
        "fcs/mag-elevator-pos-rad": abs(fdm["fcs/elevator-pos-rad"]),
        "fcs/flap-pos-deg": fdm["fcs/flap-pos-deg"], "aero/stall-hyst-norm": 0.0,
        "aero/h_b-mac-ft": fdm["aero/h_b-mac-ft"], "fcs/left-aileron-pos-rad": 0.0,
        "fcs/rudder-pos-rad": 0.0, "velocities/mach": fdm["velocities/mach"],
        "gear/gear-pos-norm": fdm["gear/gear-pos-norm"],
        "fcs/speedbrake-pos-norm": 0.0, "fcs/spoiler-pos-norm": 0.0,
        "aero/qbar-induced-psf": fdm["aero/function/qbar-induced-psf"] / qbar
        if fdm.get_property_manager().hasNode("aero/function/qbar-induced-psf") else 1.0,
    }
    props["aero/function/qbar-induced-psf"] = props["aero/qbar-induced-psf"]
    return props


def table_derivatives(fdm, flight: Flight) -> dict[str, float]:
    """Unfolded CL_* and Cm_* (about the CG) at trim from this file's reading of the XML.

    q and alpha-dot derivatives are per ``h = c/2U`` (the XML's ``ci2vel``).
    """
    root = Path(_jsbsim().get_default_root_dir())
    path = root / "aircraft" / flight.model / f"{flight.model}.xml"
    xml = XmlAero(path)
    base = _trim_props(fdm)
    chord = fdm["metrics/cbarw-ft"]
    # body-axis position of the aero reference point relative to the CG [ft]
    dx = -(fdm["metrics/aero-rp-x-in"] - fdm["inertia/cg-x-in"]) / 12.0
    dz = -(fdm["metrics/aero-rp-z-in"] - fdm["inertia/cg-z-in"]) / 12.0
    thrust = fdm["forces/fbx-prop-lbs"] / fdm["aero/qbar-psf"] / fdm["metrics/Sw-sqft"]

    def coefficients(**change):
        props = {**base}
        for key, value in change.items():
            props[key] += value
        props["fcs/mag-elevator-pos-rad"] = abs(props["fcs/elevator-pos-rad"])
        alpha = props["aero/alpha-rad"]
        lift, drag = xml.axis("LIFT", props), xml.axis("DRAG", props)
        cm_rp = xml.axis("PITCH", props)
        fz = -lift * math.cos(alpha) - drag * math.sin(alpha)
        fx = lift * math.sin(alpha) - drag * math.cos(alpha) + thrust
        cm = cm_rp + (dz * fx - dx * fz) / chord
        normal = fz * math.cos(alpha) - fx * math.sin(alpha)  # F_n/(qbar S)
        return -normal, cm

    steps = {"alpha": ("aero/alpha-rad", 1e-4), "q": ("velocities/q-aero-rad_sec", 1e-4),
             "alpha_dot": ("aero/alphadot-rad_sec", 1e-4),
             "delta_e": ("fcs/elevator-pos-rad", 1e-4)}
    out = {}
    for label, (prop, h) in steps.items():
        plus, minus = coefficients(**{prop: h}), coefficients(**{prop: -h})
        out[f"CL_{label}"] = (plus[0] - minus[0]) / (2 * h)
        out[f"Cm_{label}"] = (plus[1] - minus[1]) / (2 * h)
    # the XML's q and alpha-dot terms carry ci2vel = c/2U, set to 1 above: per h already
    return out


def fold(unfolded: Mapping[str, float], aircraft: Aircraft, flight: FlightCondition
         ) -> dict[str, float]:
    """The two-state equivalent (alpha-dot folded in) of unfolded derivatives (module doc)."""
    u, rho = flight.airspeed, flight.density
    kz = rho * u * aircraft.wing_area / (2 * aircraft.mass)
    h = aircraft.wing_chord / (2 * u)
    d = 1 + kz * h * unfolded["CL_alpha_dot"]
    cl_a = unfolded["CL_alpha"] / d
    cl_d = unfolded["CL_delta_e"] / d
    one_zq = (1 - kz * h * unfolded["CL_q"]) / d
    cl_q = -(one_zq - 1) / (kz * h)
    cma_dot = unfolded["Cm_alpha_dot"]
    return {"CL_alpha": cl_a, "CL_q": cl_q, "CL_delta_e": cl_d,
            "Cm_alpha": unfolded["Cm_alpha"] + h * cma_dot * (-kz * cl_a),
            "Cm_q": unfolded["Cm_q"] + cma_dot * one_zq,
            "Cm_delta_e": unfolded["Cm_delta_e"] + h * cma_dot * (-kz * cl_d)}


def linearised_truth(fdm, flight: Flight, aircraft: Aircraft, condition: FlightCondition
                     ) -> dict[str, float]:
    """The two-state derivatives from JSBSim's own linearisation (alpha, q rows)."""
    jsbsim = _jsbsim()
    gain = elevator_gain(flight, fdm)
    # on its own trimmed copy: FGLinearization leaves the FDM it works on frozen
    lin = jsbsim.FGLinearization(trimmed(flight))
    names = list(lin.x_names)
    a = np.array(lin.system_matrix)
    b = np.array(lin.input_matrix)
    ia, iq = names.index("Alpha"), names.index("Q")
    ie = list(lin.u_names).index("DeCmd")
    u, rho = condition.airspeed, condition.density
    kz = rho * u * aircraft.wing_area / (2 * aircraft.mass)
    km = rho * u**2 * aircraft.wing_area * aircraft.wing_chord / (2 * aircraft.pitch_inertia)
    h = aircraft.wing_chord / (2 * u)
    return {"CL_alpha": -a[ia, ia] / kz, "CL_q": -(a[ia, iq] - 1) / (kz * h),
            "CL_delta_e": -b[ia, ie] / gain / kz, "Cm_alpha": a[iq, ia] / km,
            "Cm_q": a[iq, iq] / (km * h), "Cm_delta_e": b[iq, ie] / gain / km}


# --------------------------------------------------------------------------- records


@dataclass(frozen=True)
class Case:
    """One record: aircraft, input, turbulence and noise seed."""

    aircraft: str
    input: str  # "3211" or "doublet"
    turbulence: str  # a key of TURBULENCE
    seed: int
    sign: float = 1.0
    skew: tuple[tuple[str, int], ...] = ()  # channel, 400 Hz steps late (fly's skew)

    @property
    def name(self) -> str:
        sign = "" if self.sign > 0 else "-neg"
        skew = "".join(f"-{c}{k * 2.5:+g}ms" for c, k in self.skew)
        return f"{self.aircraft}-{self.input}{sign}-{self.turbulence}-s{self.seed}{skew}"


CASES = tuple(
    Case(ac, *spec) for ac in AIRCRAFT for spec in (
        ("3211", "none", 1), ("3211", "none", 2, -1.0), ("doublet", "none", 3),
        ("3211", "light", 4), ("3211", "moderate", 5), ("doublet", "moderate", 6)))
"""The records of the benchmark: 2 aircraft x (3 calm, 3 in turbulence)."""

SKEWED_CASES = tuple(
    Case(ac, *spec) for ac in AIRCRAFT for spec in (
        ("3211", "none", 11, 1.0, ()), ("3211", "none", 12, -1.0, (("alpha", 4),)),
        ("doublet", "none", 13, 1.0, (("az", -2),)),
        ("3211", "light", 14, 1.0, (("alpha", 2), ("az", 3))),
        ("3211", "moderate", 15, 1.0, (("alpha", -2),)),
        ("doublet", "moderate", 16, 1.0, (("az", 4),)),
        ("3211", "none", 17, 1.0, (("alpha", 6), ("az", -3))),
        ("3211", "moderate", 18, -1.0, (("az", 2),))))
"""Issue 23's records: 2 aircraft x (4 calm, 4 in turbulence), held input, and channel
skews of 5 to 15 ms (alpha and az against q, late or early) on all but the first."""

DURATION = 20.0  # [s]
LEAD_IN = 10.0  # [s] flown in turbulence before the record starts (a stationary gust)


STEP_OUTPUTS = {
    "alpha": "aero/alpha-rad", "alpha_dot": "aero/alphadot-rad_sec",
    "q_aero": "velocities/q-aero-rad_sec", "elevator": "fcs/elevator-pos-rad",
    "vt": "velocities/vt-fps", "qbar": "aero/qbar-psf", "qdot": "accelerations/qdot-rad_sec2",
    "m_aero": "moments/m-aero-lbsft", "m_total": "moments/m-total-lbsft",
    "fx_aero": "forces/fbx-aero-lbs", "fz_aero": "forces/fbz-aero-lbs",
    "fx_prop": "forces/fbx-prop-lbs", "fz_prop": "forces/fbz-prop-lbs",
    "theta": "attitude/theta-rad", "iyy": "inertia/iyy-slugs_ft2",
}
"""What :func:`outputs_truth` reads from JSBSim after every simulation step."""


def maneuver(case: Case, flight: Flight) -> tuple[np.ndarray, np.ndarray]:
    """The record's time [s] and elevator command increment [rad]."""
    time = np.arange(int(round(DURATION * SAMPLE_RATE)) + 1) / SAMPLE_RATE
    return time, make_input(case.input, time, case.sign * flight.amplitude_rad, start=1.0)


def _least_squares(y: np.ndarray, columns: Mapping[str, np.ndarray]
                   ) -> tuple[dict[str, float], float]:
    """Coefficients of y on a constant and the columns; residual sd / sd of y."""
    x = np.column_stack([np.ones_like(y), *columns.values()])
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    return (dict(zip(columns, (float(c) for c in coef[1:]), strict=True)),
            float(np.std(y - x @ coef) / np.std(y)))


def outputs_truth(case: Case) -> dict[str, dict[str, float]]:
    """The third route (module docstring): JSBSim's own moments and forces over the maneuver.

    Returns ``{"unfolded": ..., "outputs": folded, "outputs_check": {...}}``; the
    check holds the relative residual of the two regressions, the pitch
    inertia JSBSim's ``qdot`` implies and the ranges of V and theta flown.
    """
    flight = AIRCRAFT[case.aircraft]
    fdm = trimmed(flight, seed=case.seed)
    aircraft, condition = aircraft_of(fdm, flight)
    gain = elevator_gain(flight, fdm)
    _, command = maneuver(case, flight)
    cmd0 = fdm["fcs/elevator-cmd-norm"]
    steps = {k: [] for k in STEP_OUTPUTS}
    for value in command:
        fdm["fcs/elevator-cmd-norm"] = cmd0 + value / gain
        for _ in range(SUBSTEPS):
            fdm.run()  # propagates first: every output below belongs to the new state
            for key, prop in STEP_OUTPUTS.items():
                steps[key].append(fdm[prop])
    s = {k: np.array(v) for k, v in steps.items()}
    area, chord = fdm["metrics/Sw-sqft"], fdm["metrics/cbarw-ft"]
    h = chord / (2 * s["vt"])
    regressors = {"alpha": s["alpha"], "q": h * s["q_aero"], "alpha_dot": h * s["alpha_dot"],
                  "delta_e": s["elevator"]}
    cm, cm_residual = _least_squares(s["m_aero"] / (s["qbar"] * area * chord), regressors)
    fx, fz = s["fx_aero"] + s["fx_prop"], s["fz_aero"] + s["fz_prop"]
    normal = -(fz * np.cos(s["alpha"]) - fx * np.sin(s["alpha"])) / (s["qbar"] * area)
    cl, cl_residual = _least_squares(normal, regressors)
    unfolded = {f"CL_{k}": v for k, v in cl.items()} | {f"Cm_{k}": v for k, v in cm.items()}
    iyy = float(np.sum(s["qdot"] * s["m_total"]) / np.sum(s["qdot"] ** 2))
    return {"unfolded": unfolded, "outputs": fold(unfolded, aircraft, condition),
            "outputs_check": {"Cm_residual": cm_residual, "CL_residual": cl_residual,
                              "iyy_from_qdot": iyy, "iyy": float(s["iyy"][0]),
                              "speed_range_fps": float(np.ptp(s["vt"])),
                              "theta_range_rad": float(np.ptp(s["theta"]))}}


def truths(fdm, flight: Flight, case: Case | None = None) -> dict[str, dict[str, float]]:
    """The table-based unfolded and folded truths, the linearisation's and (given the
    case) the outputs route's (its own calm, noise-free flight of the maneuver)."""
    aircraft, condition = aircraft_of(fdm, flight)
    unfolded = table_derivatives(fdm, flight)
    out = {"unfolded": unfolded, "tables": fold(unfolded, aircraft, condition),
           "linearisation": linearised_truth(fdm, flight, aircraft, condition)}
    if case is not None:
        route = outputs_truth(case)
        out["outputs"] = route["outputs"]
        out["outputs_unfolded"] = route["unfolded"]
        out["outputs_check"] = route["outputs_check"]
    return out


def make_record(case: Case) -> tuple[Record, dict[str, dict[str, float]]]:
    """Trim, fly the case's maneuver, add sensor noise; the record and its truths."""
    flight = AIRCRAFT[case.aircraft]
    fdm = trimmed(flight, seed=case.seed)
    aircraft, condition = aircraft_of(fdm, flight)
    truth = truths(fdm, flight, case)
    gain = elevator_gain(flight, fdm)
    set_turbulence(fdm, case.turbulence)
    if case.turbulence != "none":
        fly(fdm, np.zeros(int(LEAD_IN * SAMPLE_RATE)), gain)
    time, command = maneuver(case, flight)
    channels = fly(fdm, command, gain, dict(case.skew))
    rng = np.random.default_rng(1000 + case.seed)
    for name, sd in NOISE.items():
        channels[name] = channels[name] + sd * rng.standard_normal(time.size)
    notes = (f"JSBSim {_jsbsim().__version__} {flight.model} ({flight.kind}), level trim at "
             f"{flight.altitude_ft:g} ft, {flight.speed_kts:g} kt TAS",
             f"{case.input} on the elevator command, {np.rad2deg(flight.amplitude_rad):g} deg "
             f"amplitude, held between samples; other controls held at trim",
             f"turbulence: {case.turbulence}" + (
                 f" (Milspec Dryden, severity {TURBULENCE[case.turbulence]}, seed {case.seed})"
                 if case.turbulence != "none" else ""),
             "sensor noise sd: " + ", ".join(f"{k} {v:.3g}" for k, v in NOISE.items()),
             *([("channel skew (positive: late): " + ", ".join(
                 f"{c} {k * 1000 / (SAMPLE_RATE * SUBSTEPS):g} ms" for c, k in case.skew))]
               if case.skew else []),
             "truth: two-state equivalent (alpha-dot folded in) from the XML tables; "
             "JSBSim's linearisation: " + ", ".join(
                 f"{k}={v:.6g}" for k, v in truth["linearisation"].items()))
    record = Record(time, channels, aircraft=aircraft, flight=condition, name=case.name,
                    notes=notes, truth=dict(truth["tables"]))
    return record, truth


HOLD = 0.5 / SAMPLE_RATE  # [s]
"""The elevator's zero-order hold: the aerodynamics see each sample for one period,
on average half a sample after the sampled value (module docstring)."""


def delay_input(record: Record, delay: float) -> Record:
    """The record with its elevator delayed by ``delay`` [s] (exact, in the frequency domain).

    For the known hold of these records (:data:`HOLD`): what an estimator that
    modelled the data system would see. The elevator less the straight line
    between its end values is zero-padded to four times its length, shifted by
    ``exp(-j omega delay)`` and the line added back.
    """
    x = record.channels["elevator"]
    n = x.size
    line = x[0] + (x[-1] - x[0]) * np.arange(n) / (n - 1)
    spectrum = np.fft.rfft(x - line, 4 * n)
    omega = 2 * np.pi * np.fft.rfftfreq(4 * n, 1.0 / record.sample_rate)
    shifted = np.fft.irfft(spectrum * np.exp(-1j * omega * delay), 4 * n)[:n] + line
    notes = (*record.notes, f"elevator delayed by {delay * 1e3:g} ms (the known input hold)")
    return Record(record.time, {**record.channels, "elevator": shifted},
                  aircraft=record.aircraft, flight=record.flight, name=record.name,
                  notes=notes, truth=record.truth)


def write_cases(outdir: Path, cases=CASES, *, force: bool = True) -> dict[str, dict]:
    """Write every case's record under ``outdir`` and ``truths.json``; return the truths."""
    outdir.mkdir(parents=True, exist_ok=True)
    table = {}
    for case in cases:
        record, truth = make_record(case)
        write_record(record, outdir / f"{case.name}.csv", force=force)
        table[case.name] = {k: {p: float(v) for p, v in d.items()} for k, d in truth.items()}
    (outdir / "truths.json").write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
    return table


COMMITTED = ("c172p-3211-none-s1", "c172p-3211-moderate-s5", "c172p-doublet-moderate-s6",
             "c310-3211-none-s1", "c310-3211-moderate-s5")
"""The records kept in tests/data/jsbsim/ (compact: :func:`compact`)."""

RESOLUTION = {"elevator": 1e-6, "alpha": 1e-6, "q": 1e-6, "az": 1e-4}
"""Quantisation of the compact records [rad, rad, rad/s, m/s^2]: far below the noise."""


def compact(record: Record) -> Record:
    """The record with only elevator, alpha, q, az, quantised (:data:`RESOLUTION`).

    Keeps the committed test records small (about 45 kB each); airspeed and
    density stay in the sidecar's ``[flight]``.
    """
    channels = {k: np.round(record.channels[k] / r) * r for k, r in RESOLUTION.items()}
    notes = (*record.notes, "compact copy: elevator, alpha, q, az quantised to "
             + ", ".join(f"{k} {v:g}" for k, v in RESOLUTION.items()))
    return Record(np.round(record.time, 6), channels, aircraft=record.aircraft,
                  flight=record.flight, name=record.name, notes=notes, truth=record.truth)


def write_committed(source: Path, target: Path) -> None:
    """Copy the :data:`COMMITTED` records of ``source`` into ``target``, compact, with truths."""
    target.mkdir(parents=True, exist_ok=True)
    every = json.loads((source / "truths.json").read_text(encoding="utf-8"))
    for name in COMMITTED:
        write_record(compact(read_record(source / f"{name}.csv")), target / f"{name}.csv",
                     force=True)
    kept = {name: every[name] for name in COMMITTED}
    (target / "truths.json").write_text(json.dumps(kept, indent=1) + "\n", encoding="utf-8")


# --------------------------------------------------------------------------- measuring


def misses(estimates: Mapping[str, tuple[float, float]], truth: Mapping[str, float]
           ) -> dict[str, tuple[float, float, float]]:
    """Per parameter: (estimate, standard error, miss in standard errors)."""
    def z(p: str) -> float:  # a zero standard error (a degenerate answer) misses by inf
        se = float(estimates[p][1])
        return float((estimates[p][0] - truth[p]) / se) if se > 0 else float("inf")

    return {p: (float(estimates[p][0]), float(estimates[p][1]), z(p)) for p in PARAMS}


DIAGNOSE_RUNS = {"diagnose": ("auto", False), "diagnose-white": ("white", False),
                 "diagnose-hold-removed": ("auto", True)}
"""diagnose runs of :func:`measure`: (noise model, elevator delayed by :data:`HOLD`)."""


def measure(record: Record) -> dict[str, dict]:
    """diagnose (quasi-steady start; default and white noise model; and with the known
    input hold removed) and fit (quasi-steady, +time-delay) of one record."""
    out = {}
    for method, (noise_model, hold_removed) in DIAGNOSE_RUNS.items():
        rec = delay_input(record, HOLD) if hold_removed else record
        result = diagnose([rec], model="quasi-steady", noise_model=noise_model)
        final = result.data["final"]
        out[method] = {"model": final["model"], "band": list(result.band.band_rad_s),
                       "noise_model": final.get("noise_model"),
                       "marginalised": result.data.get("marginalised", {}),
                       "misses": misses(final["estimates"], record.truth)}
    spectrum = record_spectrum(record, tuple(out["diagnose"]["band"]))
    for name in ("quasi-steady", "quasi-steady+time-delay"):
        res = fit(spectrum, build_model(name, record.aircraft, record.flight))
        table = res.estimate_table()
        out[name] = {"misses": misses(table, record.truth)}
        if "time_delay" in table:
            out[name]["time_delay"] = list(table["time_delay"])
    return out


def with_sensors(record: Record) -> Record:
    """The record with its aircraft's length and sensor positions declared (:data:`LENGTH`).

    JSBSim's ``aero/alpha-rad`` is the flow angle at the CG and the records' az
    the total force over the mass: a vane and an accelerometer at the CG, given
    with a 0.1 m tolerance, as an instrumented aircraft's data system documents
    them. The skews and the input's hold stay undeclared.
    """
    import dataclasses

    from downwash.aircraft import SensorPositions

    model = next(k for k in LENGTH if k in record.aircraft.name)
    sensors = SensorPositions(vane_x=0.0, vane_x_tolerance=0.1, accelerometer_x=0.0,
                              accelerometer_x_tolerance=0.1)
    return record.replace(aircraft=dataclasses.replace(record.aircraft, length=LENGTH[model],
                                                       sensors=sensors))


LENGTH = {"c172p": 8.28, "c310": 8.94}  # [m] overall length of the Cessna 172P and 310


def measure_nuisances(record: Record, *, max_steps: int = 20000,
                      dynamic_pressure: bool = False,
                      band: tuple[float, float] | None = None) -> dict[str, dict]:
    """Issue 23's measure: ``sample`` and ``diagnose`` with their defaults, the data
    system's nuisances marginalised (the same builder's priors); ``band`` as
    ``--band`` gives it to both (default each one's own choice).

    ``sample`` as ``downwash sample RECORD --model quasi-steady --prior P`` runs it:
    the record's own band, the prior ``downwash prior`` writes for the record's
    aircraft, noise model and robust adjustment ``auto``, the nuisances appended.
    """
    import time

    from downwash.checks import check_record
    from downwash.estimation.dynamic_pressure import pressure_conditioned, wants_conditioning
    from downwash.posterior.run import sample_posterior
    from downwash.priors import default_prior_text
    from downwash.priors.nuisances import data_system_nuisances, prior_with_nuisances

    truth = record.truth
    model = build_model("quasi-steady", record.aircraft, record.flight)
    start = time.perf_counter()
    result = diagnose([record], model="quasi-steady", band=band,
                      dynamic_pressure="auto" if dynamic_pressure else "off")
    out = {"diagnose": {"misses": misses(result.data["final"]["estimates"], truth),
                        "marginalised": {p: v for e in result.data.get("marginalised", {})
                                         .get("effects", []) for p, v in e["parameters"].items()
                                         if not p.startswith("drift")},
                        "problems": result.data.get("marginalised", {}).get("problems", []),
                        "noise_model": result.data["final"].get("noise_model"),
                        "wall_s": time.perf_counter() - start}}
    start = time.perf_counter()
    nuisances = data_system_nuisances([check_record(record).priors], model)
    extended, prior = prior_with_nuisances(default_prior_text(model), "default", model,
                                           nuisances, aircraft=record.aircraft,
                                           outputs=model.outputs)
    spectra = [record_spectrum(record, band)]
    if dynamic_pressure and wants_conditioning([record], "auto"):  # as the CLI's setup does
        _, spectra, _ = pressure_conditioned([record], spectra, model)
    run = sample_posterior(spectra, extended, prior, seed=0,
                           max_steps=max_steps, noise_model="auto", robust="auto",
                           fit_prior=nuisances.gaussian(extended))
    post = run.tree["posterior"]
    stats = {}
    for name in prior.free:
        x = np.asarray(post[name]).ravel()
        q05, q25, q75, q95 = np.quantile(x, (0.05, 0.25, 0.75, 0.95))
        stats[name] = {"mean": float(x.mean()), "sd": float(x.std(ddof=1)), "q05": float(q05),
                       "q25": float(q25), "q75": float(q75), "q95": float(q95)}
    out["sample"] = {
        "misses": {p: (stats[p]["mean"], stats[p]["sd"],
                       (stats[p]["mean"] - truth[p]) / stats[p]["sd"]) for p in PARAMS},
        "inside90": {p: bool(stats[p]["q05"] <= truth[p] <= stats[p]["q95"]) for p in PARAMS},
        "inside50": {p: bool(stats[p]["q25"] <= truth[p] <= stats[p]["q75"]) for p in PARAMS},
        "nuisances": {n: stats[n] for n in prior.free if n not in PARAMS},
        "converged": bool(run.run.converged), "model": extended.name,
        "adjustment": str(run.tree.attrs.get("likelihood_adjustment", "none")),
        "noise_model": str(run.tree.attrs.get("noise_model", "")),
        "wall_s": time.perf_counter() - start}
    if band is not None:
        out["band_rad_s"] = [float(band[0]), float(band[1])]
    return out


def noted_band(record: Record) -> tuple[float, float] | None:
    """The ``--band`` a fit's band note suggests for the record (``None`` where it has none).

    The user's path after :func:`downwash.estimation.band_reach.band_reach_notes`:
    ``quasi-steady+time-delay`` fitted in the record's own band; where its fastest
    root lies above the band's top and the record reaches further, the band the
    note names.
    """
    import re

    from downwash.estimation.band_reach import band_reach_notes

    model = build_model("quasi-steady+time-delay", record.aircraft, record.flight)
    result = fit([record_spectrum(record)], model)
    for note in band_reach_notes([record], model, result.theta, result.band_rad_s):
        found = re.search(r"--band (\S+) (\S+) ", note)
        if found:
            return float(found.group(1)), float(found.group(2))
    return None


def summarise(results: Mapping[str, Mapping[str, dict]], method: str,
              names=("Cm_alpha", "Cm_q", "Cm_delta_e"), turbulence: bool | None = None
              ) -> tuple[float, int, int]:
    """RMS miss in standard errors, count within 2, count, over records and parameters."""
    z = [m[method]["misses"][p][2] for rec, m in results.items()
         if turbulence is None or (("-none-" not in rec) == turbulence) for p in names]
    z = np.array(z)
    return float(np.sqrt(np.mean(z**2))), int(np.sum(np.abs(z) < 2)), int(z.size)


def main(argv=None) -> int:
    """Write the records (and, with --measure, fit them and print the misses)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path)
    parser.add_argument("--measure", action="store_true")
    parser.add_argument("--only", nargs="*", default=None, help="case names")
    parser.add_argument("--reuse", action="store_true", help="measure records already written")
    parser.add_argument("--tests", type=Path, default=None,
                        help="also write the compact committed records here")
    parser.add_argument("--nuisances", action="store_true",
                        help="issue 23: the skewed cases (SKEWED_CASES), measured by sample "
                             "and diagnose with the data system marginalised")
    parser.add_argument("--dynamic-pressure", action="store_true",
                        help="with --nuisances: condition the records for the dynamic "
                             "pressure first, as --dynamic-pressure auto does")
    parser.add_argument("--follow-band-notes", action="store_true",
                        help="with --nuisances: give both the --band a fit's band note "
                             "suggests, where it suggests one (noted_band)")
    parser.add_argument("--declare-sensors", action="store_true",
                        help="with --nuisances: measure with the aircraft's length and the "
                             "vane and accelerometer at the CG declared (with_sensors)")
    args = parser.parse_args(argv)
    pool = SKEWED_CASES if args.nuisances else CASES
    cases = [c for c in pool if args.only is None or c.name in args.only]
    if not args.reuse:
        write_cases(args.outdir, cases)
    if args.tests is not None:
        write_committed(args.outdir, args.tests)
    if args.nuisances and args.measure:
        return _measure_nuisances(args.outdir, cases, args.dynamic_pressure,
                                  args.declare_sensors, args.follow_band_notes)
    if not args.measure:
        return 0
    results = {}
    for case in cases:
        record = read_record(args.outdir / f"{case.name}.csv")
        results[case.name] = measure(record)
        print(case.name, json.dumps(results[case.name]), flush=True)
    (args.outdir / "measured.json").write_text(json.dumps(results, indent=1) + "\n",
                                               encoding="utf-8")
    for method in (*DIAGNOSE_RUNS, "quasi-steady", "quasi-steady+time-delay"):
        for turb in (None, False, True):
            for names in (("Cm_alpha", "Cm_q", "Cm_delta_e"), ("CL_alpha", "CL_q", "CL_delta_e")):
                rms, within, n = summarise(results, method, names, turb)
                print(f"{method:26s} turbulence={turb!s:5s} {names[0][:2]}: RMS {rms:.2f} SE, "
                      f"{within}/{n} within 2")
    return 0


def _measure_nuisances(outdir: Path, cases, dynamic_pressure: bool = False,
                       declare_sensors: bool = False, follow_band_notes: bool = False) -> int:
    """Run :func:`measure_nuisances` on every case; print coverage and RMS z of the Cm."""
    results = {}
    for case in cases:
        record = read_record(outdir / f"{case.name}.csv")
        if declare_sensors:
            record = with_sensors(record)
        band = noted_band(record) if follow_band_notes else None
        results[case.name] = measure_nuisances(record, dynamic_pressure=dynamic_pressure,
                                               band=band)
        print(case.name, json.dumps(results[case.name]), flush=True)
    tag = ("-dynamic-pressure" * dynamic_pressure + "-sensors" * declare_sensors
           + "-band-notes" * follow_band_notes)
    (outdir / f"measured_nuisances{tag}.json").write_text(json.dumps(results, indent=1) + "\n",
                                                    encoding="utf-8")
    cm = ("Cm_alpha", "Cm_q", "Cm_delta_e")
    for turb in (None, False, True):
        for names in (cm, ("CL_alpha", "CL_q", "CL_delta_e")):
            chosen = {k: v for k, v in results.items()
                      if turb is None or (("-none-" not in k) == turb)}
            inside = sum(v["sample"]["inside90"][p] for v in chosen.values() for p in names)
            half = sum(v["sample"]["inside50"][p] for v in chosen.values() for p in names)
            for method in ("sample", "diagnose"):
                z = np.array([v[method]["misses"][p][2] for v in chosen.values()
                              for p in names])
                extra = (f", 90 % intervals hold the truth {inside}/{z.size}, 50 % {half}/{z.size}"
                         if method == "sample" else
                         f", within 1.645 se {int(np.sum(np.abs(z) < 1.645))}/{z.size}")
                print(f"{method:9s} turbulence={turb!s:5s} {names[0][:2]}: RMS z "
                      f"{np.sqrt(np.mean(z**2)):.2f}, within 2 {int(np.sum(np.abs(z) < 2))}/"
                      f"{z.size}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
