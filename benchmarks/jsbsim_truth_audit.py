r"""Audit of the JSBSim records' two-state truth, and what a two-state model can see in them.

``jsbsim_records.py`` derives the truth three ways (its module docstring): from
this project's reading of the aircraft's XML tables, from JSBSim's
``FGLinearization``, and from JSBSim's own moments and forces over the
record's maneuver flown calm and noise-free (``outputs_truth``: neither the
XML reading nor the linearisation). This script prints the three side by side
for the calm cases and, with ``--fit``, fits the package's quasi-steady model
(plain and ``+time-delay``; band to 12 and to 40 rad/s) to the noise-free
flights, as recorded (elevator held between samples) and with the sampled
elevator delayed by the known half-sample hold (10 ms, Fourier shift): the
misses that remain without any noise are what the two-state model cannot see
(structure, not noise).

Run: ``python benchmarks/jsbsim_truth_audit.py [--truths FILE] [--fit] [--cases NAME ...]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time as clock
from pathlib import Path

import numpy as np

from downwash.estimation import fit
from downwash.models import build_model
from downwash.records import Record
from downwash.spectra import record_spectrum

HERE = Path(__file__).parent


def _records_module():
    spec = importlib.util.spec_from_file_location("jsbsim_records", HERE / "jsbsim_records.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


jr = _records_module()

BANDS = ((0.2 * np.pi, 12.0), (0.2 * np.pi, 40.0))  # [rad/s] diagnose's band, and a wide one
MODELS = ("quasi-steady", "quasi-steady+time-delay")


def noise_free_fits(case) -> dict[str, dict[str, list[float]]]:
    """The package's fits to the case flown calm and without noise, per variant, band, model."""
    flight = jr.AIRCRAFT[case.aircraft]
    fdm = jr.trimmed(flight, seed=case.seed)
    aircraft, condition = jr.aircraft_of(fdm, flight)
    time, command = jr.maneuver(case, flight)
    channels = jr.fly(fdm, command, jr.elevator_gain(flight, fdm))
    held = Record(time, channels, aircraft=aircraft, flight=condition, name=case.name)
    out = {}
    for variant, record in (("held", held), ("hold removed", jr.delay_input(held, jr.HOLD))):
        for band in BANDS:
            for name in MODELS:
                res = fit(record_spectrum(record, band), build_model(name, aircraft, condition))
                table = res.estimate_table()
                out[f"{variant}, band to {band[1]:g}, {name}"] = {
                    k: [float(v[0]), float(v[1])] for k, v in table.items()}
    return out


def main(argv=None) -> int:
    """Print the three truths of the calm cases (and the noise-free fits); optionally JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--truths", type=Path, default=None,
                        help="a truths.json to compare with (default: computed here)")
    parser.add_argument("--cases", nargs="*", default=None)
    parser.add_argument("--fit", action="store_true", help="also fit the noise-free flights")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    stored = {} if args.truths is None else json.loads(args.truths.read_text(encoding="utf-8"))
    cases = [c for c in jr.CASES if c.turbulence == "none"
             and (args.cases is None or c.name in args.cases)]
    report = {}
    for case in cases:
        start = clock.perf_counter()
        flight = jr.AIRCRAFT[case.aircraft]
        truth = jr.truths(jr.trimmed(flight, seed=case.seed), flight, case)
        if case.name in stored:
            assert stored[case.name]["tables"] == truth["tables"], "stored truth is stale"
        report[case.name] = dict(truth)
        if args.fit:
            report[case.name]["noise_free"] = noise_free_fits(case)
        check = truth["outputs_check"]
        print(f"{case.name} ({clock.perf_counter() - start:.1f} s): regression residual Cm "
              f"{check['Cm_residual']:.1e}, CL {check['CL_residual']:.1e}; Iyy "
              f"{check['iyy']:.1f}, from m_total/qdot {check['iyy_from_qdot']:.1f} slug ft^2; "
              f"V range {check['speed_range_fps']:.1f} ft/s, theta range "
              f"{np.rad2deg(check['theta_range_rad']):.1f} deg")
        print(f"   {'':11s} {'tables':>9s} {'linearis.':>9s} {'outputs':>9s} (outputs-tables)")
        for p in jr.PARAMS:
            tab, lin, outp = truth["tables"][p], truth["linearisation"][p], truth["outputs"][p]
            print(f"   {p:11s} {tab:9.4f} {lin:9.4f} {outp:9.4f} ({(outp - tab) / abs(tab):+.2%})")
        for p in ("CL_alpha_dot", "Cm_alpha_dot"):
            print(f"   {p:11s} unfolded: tables {truth['unfolded'][p]:.3f}, outputs "
                  f"{truth['outputs_unfolded'][p]:.3f}")
        for label, table in report[case.name].get("noise_free", {}).items():
            ref = truth["tables"]
            misses = " ".join(f"{p} {(table[p][0] - ref[p]) / abs(ref[p]):+6.1%}"
                              for p in jr.PARAMS)
            delay = ""
            if "time_delay" in table:
                tau, se = (1e3 * v for v in table["time_delay"])
                delay = f" delay {tau:.1f} +- {se:.1f} ms"
            print(f"   noise-free fit, {label:45s} {misses}{delay}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
