"""Figure 4: downwash against the peer package aeroid on the same ATTAS record.

Record: ``fAttasElv1.mat`` (FVSysID's ATTAS elevator multistep, 25 s at
25 Hz) read by :func:`downwash.records.read_fvsysid`; skipped with a note when
the real data are absent (``DOWNWASH_DATA``). Model on both sides: the
non-dimensional quasi-steady short-period model (CL_alpha, CL_q, CL_delta_e,
Cm_alpha, Cm_q, Cm_delta_e with the ATTAS mass, inertia, area, chord and the
record's mean airspeed and density), outputs alpha and q (as in FVSysID's
reference case), trim removed the same way (mean of the first 5 samples),
priors from ``priors/attas-quasi-steady.toml`` converted to aeroid's
``Uniform``/``Normal``, walkers started around our maximum-likelihood
estimate, 32 walkers.

* downwash: frequency-domain Whittle likelihood on the suggested band with
  end terms, noise marginalised, ``sample_posterior`` to convergence.
* aeroid 0.5.0 (``aeroid.infer``): time-domain output error, a Goodman-Weare
  stretch-move ensemble sampler written in Python that evaluates walkers one
  at a time, noise sigmas sampled (half-normal priors). Its default backend
  integrates with ``solve_ivp`` (RK45, rtol 1e-8) for every evaluation: that
  cost per evaluation is measured and the time to the same ESS projected.
  The MCMC run itself uses its ``backend="jax"`` (jit-compiled fixed-step
  RK4, the ``aeroid[jax]`` extra), with a fixed number of steps.

aeroid is installed only in its own virtual environment, by default
``/tmp/aeroid-venv`` (``AEROID_PYTHON`` names another interpreter); the
benchmark creates it with ``pip install 'aeroid[jax]'`` when it is missing.
This file is also the script that runs inside that environment
(``--peer``), so it imports nothing from downwash at module level.

ESS on both sides: arviz ``ess_bulk`` on the kept draws with each walker as
a chain, the smallest over the six aerodynamic parameters.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
AEROID_VENV = Path("/tmp/aeroid-venv")
PARAMS = ("CL_alpha", "CL_q", "CL_delta_e", "Cm_alpha", "Cm_q", "Cm_delta_e")


# --------------------------------------------------------------- peer side (aeroid venv)
def _peer(spec_path: str, out_path: str) -> None:
    """Run aeroid on the exported record (inside the aeroid environment)."""
    import aeroid

    spec = json.loads(Path(spec_path).read_text())
    data_npz = np.load(spec["data"])
    kz, km, h = spec["kz"], spec["km"], spec["h"]
    data = aeroid.FlightData(time=data_npz["time"],
                             channels={k: data_npz[k] for k in ("elevator", "alpha", "q")})

    def rates(x0, x1, u, p, stack):
        za, zq, zd = -kz * p["CL_alpha"], -kz * h * p["CL_q"], -kz * p["CL_delta_e"]
        ma, mq, md = km * p["Cm_alpha"], km * h * p["Cm_q"], km * p["Cm_delta_e"]
        return stack([za * x0 + (1.0 + zq) * x1 + zd * u, ma * x0 + mq * x1 + md * u])

    def f_numpy(t, x, u, p):
        return rates(x[0], x[1], u[0], p, np.array)

    def make_jax():
        import jax.numpy as jnp

        def f_jax(t, x, u, p):
            return rates(x[0], x[1], u[0], p, jnp.stack)
        return f_jax

    ml = spec["initial"]
    priors = {}
    for name, d in spec["priors"].items():
        priors[name] = (aeroid.Uniform(d["minimum"], d["maximum"]) if d["kind"] == "Uniform"
                        else aeroid.Normal(d["mu"], d["sigma"]))
    out = {"aeroid_version": aeroid.__version__}
    # cost of one evaluation with the default (solve_ivp) backend
    model_np = aeroid.Model(states=["alpha", "q"], controls=["elevator"], parameters=dict(ml),
                            dynamics=f_numpy, name="short-period")
    times = []
    for _ in range(spec["numpy_evals"]):
        t0 = time.perf_counter()
        model_np.simulate_data(data, dict(ml))
        times.append(time.perf_counter() - t0)
    out["numpy_backend_s_per_eval"] = float(np.median(times))
    out["numpy_backend_evals_timed"] = len(times)
    # the MCMC run, jax backend
    model_jax = aeroid.Model(states=["alpha", "q"], controls=["elevator"],
                             parameters=dict(ml), dynamics=make_jax(), name="short-period")
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t0 = time.perf_counter()
        res = aeroid.infer(model_jax, data, priors, initial=ml, n_walkers=spec["n_walkers"],
                           n_steps=spec["n_steps"], seed=spec["seed"], backend="jax")
        wall = time.perf_counter() - t0
    out.update({
        "wall_s": wall, "n_steps": res.n_steps, "burn_in": res.burn_in, "thin": res.thin,
        "n_walkers": res.n_walkers, "n_evaluations": res.n_evaluations,
        "names": list(res.names), "acceptance": res.acceptance_fraction,
        "autocorr_time": res.autocorr_time, "own_ess": res.effective_sample_size,
        "r_hat": res.r_hat, "means": res.parameters, "sds": res.stderr,
        "warnings": [str(w.message) for w in caught],
    })
    # kept = chain[burn_in:][::thin].reshape(-1, p): undo the reshape
    samples = np.asarray(res.samples)
    draws = samples.reshape(-1, res.n_walkers, samples.shape[-1])
    np.save(out_path + ".draws.npy", draws)
    Path(out_path).write_text(json.dumps(out, indent=2))


# --------------------------------------------------------------- our side
def aeroid_python() -> tuple[Path | None, str]:
    """The aeroid environment's interpreter, created if needed; and what happened."""
    env = os.environ.get("AEROID_PYTHON")
    if env:
        return Path(env), f"AEROID_PYTHON={env}"
    py = AEROID_VENV / "bin" / "python"
    if py.exists():
        return py, f"existing {AEROID_VENV}"
    base = sys.executable
    steps = [[base, "-m", "venv", str(AEROID_VENV)],
             [str(py), "-m", "pip", "install", "-q", "aeroid[jax]"]]
    for cmd in steps:
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            return None, f"could not install aeroid: {' '.join(cmd)} -> {done.stderr[-500:]}"
    return py, f"created {AEROID_VENV} (pip install 'aeroid[jax]')"


def _ess(draws_walker_first: np.ndarray) -> list[float]:
    import arviz as az

    return [float(az.ess(draws_walker_first[..., i], method="bulk"))
            for i in range(draws_walker_first.shape[-1])]


def run(quick: bool = False) -> dict:
    """Both samplers on the ATTAS record."""
    import tempfile

    from downwash.models import build_model
    from downwash.posterior import sample_posterior
    from downwash.priors import load_prior
    from downwash.records import flight_file, read_fvsysid
    from downwash.spectra import record_spectrum, suggest_band

    doc = {"figure": 4, "title": "downwash vs aeroid (ATTAS fAttasElv1, quasi-steady)",
           "target": "compare wall time, ESS/s and estimates (no numeric target)"}
    path = flight_file("fAttasElv1.mat")
    if not path.exists():
        doc.update({"skipped": True, "note": f"{path} is absent (set DOWNWASH_DATA to the "
                    "folder holding flight/fAttasElv1.mat); nothing measured"})
        return doc
    rec = read_fvsysid(path)
    model = build_model("quasi-steady", rec.aircraft, rec.flight, outputs=("alpha", "q"))
    prior = load_prior(HERE.parent / "priors" / "attas-quasi-steady.toml",
                       model.parameter_names, aircraft=rec.aircraft, outputs=model.outputs,
                       model=model.name)
    band = suggest_band(rec)
    seed = 1
    # the first run in a process also pays the sampler's imports (emcee, h5py, arviz_base):
    # timed apart; the figure is the second run (the same work, warm)
    from bench_common import ref_loop

    ref_before = ref_loop()
    walls = []
    for _ in range(2):
        t0 = time.perf_counter()
        spec = record_spectrum(rec, band, outputs=("alpha", "q"))
        ours = sample_posterior(spec, model, prior, seed=seed)
        walls.append(time.perf_counter() - t0)
    wall_ours = walls[-1]
    draws = ours.run.draws()
    ess_ours = _ess(draws)
    flat = draws.reshape(-1, draws.shape[-1])
    doc["ref_loop_s_before_downwash"] = ref_before
    doc["downwash"] = {
        "band_rad_s": list(band), "n_freq": spec.n_freq, "wall_s": wall_ours,
        "wall_first_run_s": walls[0],
        "sampler_wall_s": ours.run.wall_time_s, "n_steps": ours.run.n_steps,
        "n_walkers": ours.run.n_walkers, "converged": bool(ours.run.converged),
        "max_tau": float(np.max(ours.run.tau)), "message": ours.run.message,
        "ess_bulk": dict(zip(PARAMS, ess_ours, strict=True)), "min_ess": min(ess_ours),
        "ess_per_s": min(ess_ours) / wall_ours,
        "ess_per_s_first_run": min(ess_ours) / walls[0],
        "means": dict(zip(PARAMS, map(float, flat.mean(0)), strict=True)),
        "sds": dict(zip(PARAMS, map(float, flat.std(0, ddof=1)), strict=True)),
        "ml": dict(zip(PARAMS, map(float, ours.fit.estimates), strict=True)),
        # walker-evaluations of the sampler (the ML fit's few hundred are not counted)
        "likelihood_evaluations": int(ours.run.n_steps * ours.run.n_walkers),
    }
    py, how = aeroid_python()
    doc["aeroid_environment"] = how
    if py is None:
        doc.update({"peer_failed": True, "note": how})
        return doc
    ctx = model.context
    priors = {}
    for name in PARAMS:
        d = prior.distributions[name]
        kind = type(d).__name__
        if kind == "Uniform":
            priors[name] = {"kind": kind, "minimum": d.minimum, "maximum": d.maximum}
        elif kind == "Normal":
            priors[name] = {"kind": kind, "mu": d.mu, "sigma": d.sigma}
        else:
            raise RuntimeError(f"{name}: prior {kind} has no aeroid counterpart here")
    n_steps = 300 if quick else 10000
    with tempfile.TemporaryDirectory() as tmp:
        t = np.asarray(rec.time) - rec.time[0]
        chans = {k: np.asarray(rec.channels[k], dtype=float) for k in ("elevator", "alpha", "q")}
        np.savez(Path(tmp) / "data.npz", time=t, **{k: v - v[:5].mean()
                                                      for k, v in chans.items()})
        spec_json = {"data": str(Path(tmp) / "data.npz"), "kz": ctx.kz, "km": ctx.km,
                     "h": ctx.half_chord_time, "priors": priors,
                     "initial": doc["downwash"]["ml"], "n_walkers": 32, "n_steps": n_steps,
                     "seed": seed, "numpy_evals": 3 if quick else 7}
        (Path(tmp) / "spec.json").write_text(json.dumps(spec_json))
        out = Path(tmp) / "out.json"
        env = dict(os.environ)
        env.pop("PYTHONPATH", None)
        ref_peer = ref_loop()
        done = subprocess.run([str(py), __file__, "--peer", str(Path(tmp) / "spec.json"),
                               str(out)], capture_output=True, text=True, env=env, check=False)
        doc["ref_loop_s_before_aeroid"] = ref_peer
        if done.returncode != 0:
            doc.update({"peer_failed": True, "note": f"aeroid run failed: {done.stderr[-2000:]}"})
            return doc
        peer = json.loads(out.read_text())
        peer_draws = np.load(str(out) + ".draws.npy")  # (draw, walker, p)
    walker_first = np.swapaxes(peer_draws, 0, 1)[..., : len(PARAMS)]
    ess_peer = _ess(walker_first)
    tau = [peer["autocorr_time"][n] for n in PARAMS]
    n_post = peer["n_steps"] - peer["burn_in"]
    peer.update({
        "ess_bulk": dict(zip(PARAMS, ess_peer, strict=True)), "min_ess": min(ess_peer),
        "ess_per_s": min(ess_peer) / peer["wall_s"],
        "s_per_eval_jax": peer["wall_s"] / peer["n_evaluations"],
        "post_burn_in_over_max_tau": n_post / max(tau),
        "converged_50_tau": n_post > 50 * max(tau),
    })
    # the default (solve_ivp) backend: projected wall for the same number of evaluations
    peer["numpy_backend_projected_wall_s"] = peer["numpy_backend_s_per_eval"] * \
        peer["n_evaluations"]
    peer["numpy_backend_projected_ess_per_s"] = min(ess_peer) / \
        peer["numpy_backend_projected_wall_s"]
    doc["aeroid"] = peer
    agree = {}
    for n in PARAMS:
        mo, so = doc["downwash"]["means"][n], doc["downwash"]["sds"][n]
        ma, sa = peer["means"][n], peer["sds"][n]
        agree[n] = {"downwash": [mo, so], "aeroid": [ma, sa],
                    "shift_in_downwash_sd": (ma - mo) / so,
                    "sd_ratio_aeroid_over_downwash": sa / so}
    doc["agreement"] = agree
    doc["max_abs_shift_sd"] = max(abs(a["shift_in_downwash_sd"]) for a in agree.values())
    doc["ess_per_s_ratio"] = doc["downwash"]["ess_per_s"] / peer["ess_per_s"]
    doc["ess_per_s_ratio_first_run"] = doc["downwash"]["ess_per_s_first_run"] / peer["ess_per_s"]
    return doc


def summary(doc: dict) -> dict:
    """One row of the summary table."""
    if doc.get("skipped") or doc.get("peer_failed"):
        return {"what": "vs aeroid (ATTAS)", "number": doc["note"][:120],
                "target": "compare", "status": "not measured"}
    d, a = doc["downwash"], doc["aeroid"]
    return {"what": "vs aeroid on ATTAS (quasi-steady, alpha+q)",
            "number": f"downwash {d['wall_s']:.1f} s, ESS/s {d['ess_per_s']:.0f}; aeroid (jax) "
                      f"{a['wall_s']:.0f} s, ESS/s {a['ess_per_s']:.1f} "
                      f"({doc['ess_per_s_ratio']:.0f} x); aeroid default backend projected "
                      f"ESS/s {a['numpy_backend_projected_ess_per_s']:.3f}; means differ by "
                      f"<= {doc['max_abs_shift_sd']:.2f} sd",
            "target": "compare (no numeric target)", "status": "measured"}


def markdown(doc: dict) -> list[str]:
    """The figure's section of RESULTS.md."""
    lines = ["## 4. Against aeroid (ATTAS)", "", f"`{doc['command']}`."]
    if doc.get("skipped") or doc.get("peer_failed"):
        return [*lines, "", f"Not measured: {doc['note']}"]
    d, a = doc["downwash"], doc["aeroid"]
    lines += [
        "", f"Record fAttasElv1 (ATTAS), quasi-steady model, outputs alpha and q, prior "
        "`priors/attas-quasi-steady.toml`, 32 walkers from our ML estimate on both sides. "
        f"downwash: {d['n_freq']} frequencies in {d['band_rad_s'][0]:.2f}-"
        f"{d['band_rad_s'][1]:.2f} rad/s with end terms. aeroid {a['aeroid_version']} "
        f"({doc['aeroid_environment']}): `infer(backend=\"jax\")`, {a['n_steps']} steps, "
        f"burn-in {a['burn_in']}, its own noise sigmas sampled.", "",
        "| | downwash | aeroid (jax backend) |", "|---|---|---|",
        f"| wall time [s] | {d['wall_s']:.2f} (sampler {d['sampler_wall_s']:.2f}; first run "
        f"in the process {d.get('wall_first_run_s', float('nan')):.2f}) | "
        f"{a['wall_s']:.1f} (jit compile included) |",
        f"| steps x walkers | {d['n_steps']} x {d['n_walkers']} | {a['n_steps']} x "
        f"{a['n_walkers']} |",
        f"| converged (chain > 50 tau) | {d['converged']} (max tau {d['max_tau']:.0f}) | "
        f"{a['converged_50_tau']} (post-burn-in steps / max tau = "
        f"{a['post_burn_in_over_max_tau']:.1f}) |",
        f"| smallest ESS_bulk (6 aerodynamic parameters) | {d['min_ess']:.0f} | "
        f"{a['min_ess']:.0f} |",
        f"| ESS per second | {d['ess_per_s']:.0f} | {a['ess_per_s']:.2f} |",
        f"| likelihood evaluations | {d['likelihood_evaluations']} | {a['n_evaluations']} |",
        f"| cost per evaluation [us] | "
        f"{1e6 * d['sampler_wall_s'] / d['likelihood_evaluations']:.1f}"
        f" (sampler wall / walker-evaluations) | {1e6 * a['s_per_eval_jax']:.0f} (jax RK4); "
        f"{1e6 * a['numpy_backend_s_per_eval']:.0f} (default solve_ivp backend) |",
        f"| reference loop before the run [s] | {doc.get('ref_loop_s_before_downwash', 0):.3f} | "
        f"{doc.get('ref_loop_s_before_aeroid', 0):.3f} |",
        "", f"ESS/s ratio downwash / aeroid (jax): {doc['ess_per_s_ratio']:.0f} x (downwash's "
        f"first run in its process, imports included: "
        f"{doc.get('ess_per_s_ratio_first_run', float('nan')):.0f} x). With "
        "aeroid's default backend (solve_ivp) the same run would take about "
        f"{a['numpy_backend_projected_wall_s'] / 3600:.1f} h (measured cost per evaluation "
        f"x {a['n_evaluations']} evaluations), an ESS/s of about "
        f"{a['numpy_backend_projected_ess_per_s']:.3f}.", "",
        "Estimates (posterior mean and sd):", "",
        "| parameter | downwash | aeroid | shift [downwash sd] | sd ratio aeroid/downwash |",
        "|---|---|---|---|---|"]
    for n, g in doc["agreement"].items():
        lines.append(f"| {n} | {g['downwash'][0]:.4g} +- {g['downwash'][1]:.2g} | "
                     f"{g['aeroid'][0]:.4g} +- {g['aeroid'][1]:.2g} | "
                     f"{g['shift_in_downwash_sd']:+.2f} | "
                     f"{g['sd_ratio_aeroid_over_downwash']:.2f} |")
    if a.get("warnings"):
        lines += ["", "aeroid warned: " + "; ".join(sorted(set(a["warnings"])))]
    return lines


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "--peer":
    _peer(sys.argv[2], sys.argv[3])
