r"""How much of a turbulent JSBSim record is the gust: noise-free flights, the gust's own rates.

The issue-23 records in turbulence (``jsbsim_records.py``: Milspec Dryden,
``atmosphere/turb-type`` 3) are flown again here without sensor noise, the
same trim, lead-in and 3-2-1-1, with three more channels read at each sample:
JSBSim's gust pitch rate ``atmosphere/q-turb-rad_sec`` (its pitching moment
sees ``velocities/q-aero-rad_sec``, the body rate less the gust's), and the
inertial angle of attack ``atan(w / u)`` beside the air-relative
``aero/alpha-rad`` the records hold. Then the package's quasi-steady model,
plain and with the vane offset free, is fitted under white and per-band
correlated noise, the elevator's 10 ms hold removed (a Fourier shift), as
recorded and with q replaced by the aerodynamic rate: what the data system
and the model can and cannot see when the air moves.

Run: ``python benchmarks/jsbsim_turbulence.py [--cases c172p:light:14 ...] [--out FILE]``
(needs ``jsbsim``; about 2 s a case). Writes ``results/jsbsim_turbulence.json``.
"""

from __future__ import annotations

import argparse
import platform
import time as clock
from pathlib import Path

import numpy as np

from downwash.estimation import fit
from downwash.likelihood import NoiseSpec
from downwash.models import build_model
from downwash.records import Record
from downwash.spectra import record_spectrum

HERE = Path(__file__).parent
DEFAULT_CASES = ("c172p:light:14", "c172p:moderate:15", "c310:light:14", "c310:moderate:15")


def fly_with_gusts(jr, case) -> tuple[Record, dict[str, np.ndarray], dict[str, float]]:
    """The case flown noise-free; the record, the extra channels and the truth."""
    flight = jr.AIRCRAFT[case.aircraft]
    fdm = jr.trimmed(flight, seed=case.seed)
    aircraft, condition = jr.aircraft_of(fdm, flight)
    truth = dict(jr.truths(fdm, flight, None)["tables"])
    gain = jr.elevator_gain(flight, fdm)
    jr.set_turbulence(fdm, case.turbulence)
    jr.fly(fdm, np.zeros(int(jr.LEAD_IN * jr.SAMPLE_RATE)), gain)
    time, command = jr.maneuver(case, flight)
    n = command.size
    names = ("elevator", "alpha", "q", "az", "airspeed", "density", "theta")
    ch = {k: np.empty(n) for k in (*names, "q_aero", "q_turb", "alpha_inertial")}
    cmd0 = fdm["fcs/elevator-cmd-norm"]
    mass = fdm["inertia/mass-slugs"] * jr.SLUG
    for k in range(n):
        fdm["fcs/elevator-cmd-norm"] = cmd0 + command[k] / gain
        for step in range(jr.SUBSTEPS):
            fdm.run()
            if step:
                continue  # every channel after the sample's first step, as jr.fly reads them
            ch["q"][k] = fdm["velocities/q-rad_sec"]
            ch["theta"][k] = fdm["attitude/theta-rad"]
            ch["elevator"][k] = fdm["fcs/elevator-pos-rad"]
            ch["alpha"][k] = fdm["aero/alpha-rad"]
            ch["az"][k] = fdm["forces/fbz-total-lbs"] * jr.LBF / mass
            ch["airspeed"][k] = fdm["velocities/vt-fps"] * jr.FT
            ch["density"][k] = fdm["atmosphere/rho-slugs_ft3"] * jr.SLUG_FT3
            ch["q_aero"][k] = fdm["velocities/q-aero-rad_sec"]
            ch["q_turb"][k] = fdm["atmosphere/q-turb-rad_sec"]
            ch["alpha_inertial"][k] = np.arctan2(fdm["velocities/w-fps"], fdm["velocities/u-fps"])
    record = Record(time, {k: ch[k] for k in names}, aircraft=aircraft, flight=condition,
                    name=case.name)
    return record, ch, truth


def fits(jr, record: Record, truth: dict[str, float]) -> list[dict]:
    """Plain and vane-offset quasi-steady fits, white and correlated, the hold removed."""
    record = jr.delay_input(record, jr.HOLD)
    spec = record_spectrum(record)
    rows = []
    for name in ("quasi-steady", "quasi-steady+alpha-vane-offset"):
        model = build_model(name, record.aircraft, record.flight)
        for noise in ("white", "bands-correlated"):
            result = fit(spec, model, noise_model=NoiseSpec(noise))
            table = result.estimate_table()
            rows.append({"model": name, "noise_model": noise, "loglik": float(result.loglik),
                         "miss_percent": {p: 100.0 * (table[p][0] - truth[p]) / abs(truth[p])
                                          for p in jr.PARAMS},
                         "vane_offset_m": (float(table["vane_offset"][0])
                                           if "vane_offset" in table else None)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES),
                    help="aircraft:turbulence:seed (a 3-2-1-1, no skews)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "jsbsim_turbulence.json")
    args = ap.parse_args(argv)
    import jsbsim_records as jr  # beside this script (benchmarks/ is its sys.path[0])
    from bench_common import write_report

    started = clock.perf_counter()
    report = {"date": clock.strftime("%Y-%m-%d %H:%M UTC", clock.gmtime()),
              "machine": platform.platform(), "cases": {}}
    for text in args.cases:
        aircraft, turbulence, seed = text.split(":")
        case = jr.Case(aircraft, "3211", turbulence, int(seed), 1.0, ())
        record, ch, truth = fly_with_gusts(jr, case)
        rms = {k: float(np.std(v)) for k, v in (("q", ch["q"]), ("q_turb", ch["q_turb"]),
                                                 ("gust_alpha", ch["alpha"] - ch["alpha_inertial"]),
                                                 ("alpha", ch["alpha"]))}
        variants = {"as recorded": record,
                    "q = q_aero": record.replace(channels={**record.channels, "q": ch["q_aero"]})}
        entry = {"rms": rms, "fits": {tag: fits(jr, rec, truth) for tag, rec in variants.items()}}
        report["cases"][text] = entry
        print(f"{text}: RMS q {rms['q']:.4f}, gust q {rms['q_turb']:.4f} rad/s; alpha "
              f"{rms['alpha']:.4f}, its gust part {rms['gust_alpha']:.4f} rad")
        for tag, rows in entry["fits"].items():
            for row in rows:
                misses = " ".join(f"{p} {v:+.0f}%" for p, v in row["miss_percent"].items())
                vane = ("" if row["vane_offset_m"] is None
                        else f" vane {row['vane_offset_m']:+.1f} m")
                print(f"  {tag:12s} {row['model']:31s} {row['noise_model']:17s} "
                      f"logL {row['loglik']:7.1f}  {misses}{vane}")
    write_report(report, args.out, started)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
