"""Designs flown and fitted as a user would: predicted against achieved, on two simulators.

Usage::

    python benchmarks/design_flown.py WORKDIR [--seeds 10] [--draws 48] [--quick]
                                      [--only seed,c172p,separation] [--max-frequency RAD_S]

Every step is a ``downwash`` command (``prior``, ``design --json``, ``fit --json``)
run in-process on files under ``WORKDIR``, as a user would run them:

- ``seed``: the seed aircraft, unsteady-downwash, the prior
  ``downwash prior --aircraft seed`` writes (main's: Normal(0, 100) derivatives);
  targets Cm_q and downwash_product; the designed multisine and multistep, the
  package's multisine and 3-2-1-1 of the same peak, each flown with
  ``downwash simulate`` (realistic noise, ``--seeds`` seeds) at Table 2's truth
  and fitted with ``downwash fit``.
- ``c172p``: JSBSim's Cessna 172P (benchmarks/jsbsim_records.py: trim at 4000
  ft, 100 kt; the input held between samples; sensor noise as those records
  have it), quasi-steady, the prior ``downwash prior --aircraft SIDECAR``
  writes; targets Cm_alpha and Cm_q; the same four inputs flown once in JSBSim
  (calm: deterministic), the noise added with ``--seeds`` seeds, each fitted
  with ``downwash fit``. Then the same designs against a pilot estimate
  (``design --estimate``: the fit of the 3-2-1-1's first flight).
- ``separation``: the seed aircraft, unsteady-downwash+time-delay+alpha-vane-offset,
  the nuisances marginalised with prior sds 5 ms and 0.2 m (``--nuisance``);
  ``design --max-correlation 0.9`` for Cm_q,downwash_product, the 3-2-1-1's
  expected |r| beside it, both flown and fitted (the nuisances free in the fit);
  and Cm_q,Cm_alpha_dot with quasi-steady+alpha-dot.

*predicted*: the design's expected sd (mean over its plausible aircraft, with
the 10-90 % range); *at truth*: the same Laplace sd at the true aircraft;
*achieved*: the mean standard error ``downwash fit`` reports over the flights;
*spread*: the sd of the estimates over the flights; *error*: mean estimate
minus truth. Writes ``benchmarks/results/design_flown.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from downwash.aircraft import SEED_TRUTH, load_aircraft
from downwash.cli import main as cli
from downwash.design import baseline_inputs, make_problem, score_input
from downwash.models import build_model
from downwash.priors import load_prior
from downwash.records import DataSystem, Record, write_record
from downwash.simulation import read_input_file

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
import jsbsim_records as jsb  # noqa: E402  (a benchmark module beside this one)

HELD = DataSystem(sample_rate_hz=jsb.SAMPLE_RATE, input_hold="zoh")
"""JSBSim's records: the elevator command held between samples (their data system)."""


def run(argv: list[str]) -> dict:
    """A ``downwash`` command in-process; its JSON output (or raise with its error)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli(argv)
    if code != 0:
        raise RuntimeError(f"downwash {' '.join(argv)}: exit {code}: {err.getvalue().strip()}")
    text = out.getvalue()
    return json.loads(text) if text.lstrip().startswith("{") else {"text": text}


def design(work: Path, name: str, common: list[str], family: str, extra=()) -> dict:
    path = work / f"{name}.csv"
    data = run(["design", *common, "--family", family, "--out", str(path), "--overwrite",
                "--json", *extra])
    data["path"] = str(path)
    return data


def baseline_files(work: Path, stem: str, problem, peak: float) -> dict[str, Path]:
    """The package's multisine and 3-2-1-1 of the designed peak, as input files."""
    from downwash.design import write_input_file

    out = {}
    for name, u in baseline_inputs(problem, peak).items():
        if name in ("multisine", "3211"):
            path = work / f"{stem}-{name}.csv"
            write_input_file(path, problem.time, u)
            out[name] = path
    return out


def summarise(fits: list[dict], truth: dict, targets, pairs) -> dict:
    est = np.array([[f["estimates"][t][0] for t in targets] for f in fits])
    se = np.array([[f["estimates"][t][1] for t in targets] for f in fits])
    out = {"achieved_se": dict(zip(targets, se.mean(axis=0).tolist(), strict=True)),
           "spread": dict(zip(targets, est.std(axis=0, ddof=1).tolist(), strict=True))
           if len(fits) > 1 else {},
           "error": dict(zip(targets, (est.mean(axis=0) - [truth[t] for t in targets]).tolist(),
                             strict=True)),
           "rms_error": dict(zip(targets, np.sqrt(np.mean((est - [truth[t] for t in targets])
                                                          ** 2, axis=0)).tolist(), strict=True)),
           "noise_model": sorted({f.get("noise_model", "white") for f in fits}),
           "r": {}}
    for a, b in pairs:
        names = fits[0]["correlation"]["names"]
        rs = [abs(np.array(f["correlation"]["matrix"])[names.index(a), names.index(b)])
              for f in fits]
        out["r"][f"{a}/{b}"] = float(np.mean(rs))
    return out


def fly_simulated(work: Path, stem: str, input_path: Path, model: str, seeds, extra=(),
                  duration: float = 20.0):
    fits = []
    for s in seeds:
        rec = work / f"{stem}-s{s}.csv"
        run(["simulate", "--aircraft", "seed", "--model", model, "--input", str(input_path),
             "--duration", f"{duration:g}", "--noise", "realistic", "--seed", str(s),
             "--out", str(rec), "--overwrite", *extra])
        fits.append(run(["fit", str(rec), "--model", model, "--json"]))
    return fits


def seed_case(work: Path, seeds, draws: int) -> dict:
    print("[seed] prior and designs", flush=True)
    prior = work / "seed-prior.toml"
    run(["prior", "--aircraft", "seed", "--model", "unsteady-downwash", "--out", str(prior),
         "--overwrite"])
    common = ["--aircraft", "seed", "--model", "unsteady-downwash", "--prior", str(prior),
              "--duration", "20", "--amplitude-deg", "2", "--target", "Cm_q,downwash_product",
              "--prior-draws", str(draws)]
    targets = ("Cm_q", "downwash_product")
    return flown_case(work, "seed", common, targets, dict(SEED_TRUTH), prior,
                      lambda stem, path: fly_simulated(work, stem, path, "unsteady-downwash",
                                                       seeds),
                      ("seed", None), "unsteady-downwash")


def flown_case(work, stem, common, targets, truth, prior, fly, aircraft, model_name,
               estimate_from: str | None = None, extra_design=()) -> dict:
    """Design both families, fly them and the package's inputs of the same peak, fit."""
    case = {"inputs": {}, "commands": {"design": ["downwash", "design", *common]}}
    designs = {}
    for family in ("multisine", "multistep"):
        t0 = time.perf_counter()
        designs[family] = design(work, f"{stem}-designed-{family}", common, family,
                                 extra_design)
        designs[family]["design_s"] = time.perf_counter() - t0
        print(f"[{stem}] designed {family} in {designs[family]['design_s']:.0f} s: "
              f"{designs[family]['description'][:120]}", flush=True)
    ac, flight = load_aircraft(aircraft[0]) if aircraft[1] is None else aircraft[1]
    model = build_model(model_name, ac, flight)
    pset = load_prior(str(prior), model.parameter_names, aircraft=ac, model=model.name)
    theta = np.array([truth[p] for p in model.parameter_names])
    pairs = [(a, b) for i, a in enumerate(targets) for b in targets[i + 1:]]
    flown: dict[str, list[dict]] = {}
    for family, d in designs.items():
        problem = make_problem(model, pset, duration=d["duration_s"],
                               amplitude_rad=d["amplitude_rad"], targets=targets, n_draws=4)
        files = {f"designed {family}": Path(d["path"]),
                 **{f"{k} (of the {family}'s peak)": v for k, v in
                    baseline_files(work, f"{stem}-{family}", problem,
                                   d["amplitude_rad"]).items()}}
        for name, path in files.items():
            _, u = read_input_file(path)
            key = "designed" if name.startswith("designed") else name.split(" ")[0]
            at = score_input(problem, u, theta)
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            if digest not in flown:  # the baselines of two designs of one peak: fly once
                flown[digest] = fly(f"{stem}-{name.replace(' ', '_').replace('(', '')}"
                                    .replace(")", "").replace("'", ""), path)
            fits = flown[digest]
            entry = {"predicted_sd": d["expected_sd"][key],
                     "predicted_range": d["scores"][key]["sd_range"],
                     "predicted_r": {p: d["scores"][key]["r"].get(p) for p in
                                     (f"{a}/{b}" for a, b in pairs)},
                     "at_truth_sd": at.sd, "at_truth_r": at.ridge_r,
                     "peak_deg": float(np.degrees(np.max(np.abs(u)))),
                     **summarise(fits, truth, targets, pairs)}
            case["inputs"][name] = entry
            print(f"[{stem}] {name}: predicted {fmt(entry['predicted_sd'])} at truth "
                  f"{fmt(entry['at_truth_sd'])} achieved {fmt(entry['achieved_se'])} "
                  f"spread {fmt(entry['spread'])} error {fmt(entry['error'])}", flush=True)
    case["designs"] = {k: {kk: v for kk, v in d.items() if kk not in ("scores",)}
                       for k, d in designs.items()}
    return case


def fmt(d: dict) -> str:
    return "{" + ", ".join(f"{k} {v:.3g}" for k, v in d.items()) + "}"


def c172p_case(work: Path, seeds, draws: int, max_frequency: float | None = None,
               dynamic_pressure: bool = False, geometry: bool = False) -> dict:
    """JSBSim's Cessna 172P: designs from the prior, then against a pilot estimate.

    ``max_frequency`` [rad/s]: the designs' ``--max-frequency`` (default the command's).
    ``dynamic_pressure``: every fit (the pilot's too) with ``--dynamic-pressure auto``.
    ``geometry``: the aircraft file also gives the wing span and the tail area
    (JSBSim's ``metrics/bw-ft``, ``metrics/Sh-sqft``: what an owner knows), so
    ``downwash prior --aircraft`` centres the derivatives on the geometry.
    """
    fit_extra = ["--dynamic-pressure", "auto"] if dynamic_pressure else []
    flight = jsb.AIRCRAFT["c172p"]
    fdm0 = jsb.trimmed(flight)
    aircraft, condition = jsb.aircraft_of(fdm0, flight)
    truth = jsb.truths(fdm0, flight)["tables"]
    amplitude = float(np.degrees(flight.amplitude_rad))
    sidecar = work / "c172p-aircraft.toml"  # the [aircraft] and [flight] of its records
    sidecar.write_text(
        "[aircraft]\n" f'name = "{aircraft.name}"\n'
        + "".join(f"{k} = {getattr(aircraft, k)!r}\n" for k in
                  ("mass", "pitch_inertia", "wing_area", "wing_chord", "tail_arm"))
        + (f"wing_span = {fdm0['metrics/bw-ft'] * jsb.FT!r}\n"
           f"tail_area = {fdm0['metrics/Sh-sqft'] * jsb.FT**2!r}\n" if geometry else "")
        + f"\n[flight]\nairspeed = {condition.airspeed!r}\ndensity = {condition.density!r}\n",
        encoding="utf-8")
    prior = work / "c172p-prior.toml"
    run(["prior", "--aircraft", str(sidecar), "--model", "quasi-steady", "--out", str(prior),
         "--overwrite"])
    flown_cache: dict[str, dict[str, np.ndarray]] = {}

    def fly(stem: str, path: Path) -> list[dict]:
        t, u = read_input_file(path)
        key = str(path)
        if key not in flown_cache:  # calm JSBSim is deterministic: fly once
            fdm = jsb.trimmed(flight)
            gain = jsb.elevator_gain(flight, fdm)
            flown_cache[key] = jsb.fly(fdm, u, gain)
        fits = []
        for s in seeds:
            rng = np.random.default_rng(1000 + s)
            channels = {k: v.copy() for k, v in flown_cache[key].items()}
            for name, sd in jsb.NOISE.items():
                channels[name] = channels[name] + sd * rng.standard_normal(t.size)
            rec = Record(t, channels, aircraft=aircraft, flight=condition, name=f"{stem}-s{s}",
                         notes=(f"JSBSim c172p, input {path.name}, noise seed {s}",),
                         truth=dict(truth), data_system=HELD)
            out = work / f"{stem}-s{s}.csv"
            write_record(rec, out, force=True)
            fits.append(run(["fit", str(out), "--model", "quasi-steady", "--json",
                             *fit_extra]))
        return fits

    common = ["--aircraft", str(sidecar), "--model", "quasi-steady", "--prior", str(prior),
              "--duration", "20", "--amplitude-deg", f"{amplitude:g}", "--target",
              "Cm_alpha,Cm_q", "--prior-draws", str(draws),
              *(("--max-frequency", f"{max_frequency:g}") if max_frequency else ())]
    targets = ("Cm_alpha", "Cm_q")
    case = {"prior": flown_case(work, "c172p", common, targets, truth, prior, fly,
                                (None, (aircraft, condition)), "quasi-steady")}
    # the pilot estimate: the first flight of the package's 3-2-1-1 of the full amplitude
    pb = make_problem(build_model("quasi-steady", aircraft, condition),
                      load_prior(str(prior), build_model("quasi-steady", aircraft,
                                                         condition).parameter_names),
                      duration=20.0, amplitude_rad=np.radians(amplitude), n_draws=4)
    first = baseline_files(work, "c172p-pilot", pb, np.radians(amplitude))["3211"]
    pilot_fit = fly("c172p-pilot-3211", first)[0]
    estimate = work / "c172p-pilot-fit.json"
    estimate.write_text(json.dumps(pilot_fit), encoding="utf-8")
    case["estimate"] = flown_case(work, "c172p-est", common, targets, truth, prior, fly,
                                  (None, (aircraft, condition)), "quasi-steady",
                                  extra_design=("--estimate", str(estimate)))
    case["truth"] = dict(truth)
    case["pilot_estimate"] = {t: pilot_fit["estimates"][t] for t in targets}
    return case


def separation_case(work: Path, seeds, draws: int) -> dict:
    """Cm_q and downwash_product with the data system's nuisances marginalised; Cm_alpha_dot."""
    model = "unsteady-downwash+time-delay+alpha-vane-offset"
    prior = work / "sep-prior.toml"
    run(["prior", "--aircraft", "seed", "--model", model, "--out", str(prior), "--overwrite"])
    pilot = work / "sep-pilot.csv"
    run(["simulate", "--model", model, "--input", "3211", "--duration", "20", "--seed", "99",
         "--out", str(pilot), "--overwrite"])
    pilot_fit = run(["fit", str(pilot), "--model", model, "--json"])
    estimate = work / "sep-pilot-fit.json"
    estimate.write_text(json.dumps(pilot_fit), encoding="utf-8")
    nuisance = "time_delay=0.005,vane_offset=0.2"
    targets = ("Cm_q", "downwash_product")
    pairs = [targets, ("Cm_alpha", "downwash_product")]
    truth = {**SEED_TRUTH, "time_delay": 0.0, "vane_offset": 0.0}
    case = {"model": model, "nuisance": nuisance, "designs": {}}
    for label, extra in (("prior", ()), ("estimate", ("--estimate", str(estimate)))):
        for family in ("multisine", "multistep"):
            stem = f"sep-{label}-{family}"
            t0 = time.perf_counter()
            d = design(work, stem, ["--aircraft", "seed", "--model", model, "--prior",
                                    str(prior), "--duration", "20", "--amplitude-deg", "2",
                                    "--target", ",".join(targets), "--nuisance", nuisance,
                                    "--prior-draws", str(draws), "--max-correlation", "0.9",
                                    "--max-duration", "60", *extra], family)
            entry = {"durations_tried": d["durations_tried"], "duration_s": d["duration_s"],
                     "design_s": time.perf_counter() - t0, "description": d["description"],
                     "expected_r": {k: d["scores"][k]["r"] for k in ("designed", "3211")},
                     "notes": d["notes"]}
            print(f"[separation] {label} {family}: tried {d['durations_tried']}", flush=True)
            if label == "estimate":
                pb = make_problem(build_model(model, *load_aircraft("seed")),
                                  load_prior(str(prior), build_model(model, *load_aircraft(
                                      "seed")).parameter_names, model=model),
                                  duration=d["duration_s"], amplitude_rad=d["amplitude_rad"],
                                  targets=targets, n_draws=4)
                base = baseline_files(work, stem, pb, d["amplitude_rad"])["3211"]
                entry["flown"] = {}
                for name, path in (("designed", Path(d["path"])), ("3211", base)):
                    fits = fly_simulated(work, f"{stem}-{name}", path, model, seeds,
                                         duration=d["duration_s"])
                    entry["flown"][name] = summarise(fits, truth, targets, pairs)
                    print(f"[separation] flown {name}: |r| {entry['flown'][name]['r']}",
                          flush=True)
            case["designs"][f"{label} {family}"] = entry
    adot_prior = work / "adot-prior.toml"
    run(["prior", "--aircraft", "seed", "--model", "quasi-steady+alpha-dot", "--out",
         str(adot_prior), "--overwrite"])
    d = design(work, "adot", ["--aircraft", "seed", "--model", "quasi-steady+alpha-dot",
                              "--prior", str(adot_prior), "--duration", "20", "--amplitude-deg",
                              "2", "--target", "Cm_q,Cm_alpha_dot", "--prior-draws", str(draws),
                              "--max-correlation", "0.9", "--max-duration", "60"],
               "multisine")
    case["Cm_alpha_dot"] = {"durations_tried": d["durations_tried"], "notes": d["notes"],
                            "expected_sd": d["expected_sd"],
                            "expected_r": {k: d["scores"][k]["r"] for k in ("designed", "3211")}}
    print(f"[separation] Cm_q/Cm_alpha_dot: tried {d['durations_tried']}", flush=True)
    return case


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("workdir", type=Path)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--draws", type=int, default=48)
    parser.add_argument("--only", default="seed,c172p")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--max-frequency", type=float, default=None, metavar="RAD_S",
                        help="the c172p designs' --max-frequency (results file tagged)")
    parser.add_argument("--dynamic-pressure", action="store_true",
                        help="the c172p fits with --dynamic-pressure auto (results file tagged)")
    parser.add_argument("--aircraft-geometry", action="store_true",
                        help="the c172p aircraft file gives its wing span and tail area "
                             "(results file tagged)")
    args = parser.parse_args()
    seeds = list(range(1, 1 + (3 if args.quick else args.seeds)))
    draws = 8 if args.quick else args.draws
    args.workdir.mkdir(parents=True, exist_ok=True)
    report = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": {"cpu": platform.processor() or platform.machine(),
                          "cores": os.cpu_count(), "python": platform.python_version(),
                          "load_start": list(os.getloadavg())},
              "seeds": len(seeds), "draws": draws, "cases": {}}
    t0 = time.perf_counter()
    cases = {"seed": seed_case, "c172p": c172p_case, "separation": separation_case}
    for name in args.only.split(","):
        extra = ({"max_frequency": args.max_frequency, "dynamic_pressure": args.dynamic_pressure,
                  "geometry": args.aircraft_geometry} if name == "c172p" else {})
        report["cases"][name] = cases[name](args.workdir, seeds, draws, **extra)
    report["max_frequency_rad_s"] = args.max_frequency
    report["dynamic_pressure"] = args.dynamic_pressure
    report["aircraft_geometry"] = args.aircraft_geometry
    report["wall_s"] = time.perf_counter() - t0
    report["machine"]["load_end"] = list(os.getloadavg())
    tag = "_quick" if args.quick else ""
    tag += f"_maxf{args.max_frequency:g}" if args.max_frequency else ""
    tag += "_qbar" if args.dynamic_pressure else ""
    tag += "_geometry" if args.aircraft_geometry else ""
    out = ROOT / "results" / f"design_flown{tag}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out} ({report['wall_s']:.0f} s)")


if __name__ == "__main__":
    main()
