"""The report's next step: the final answer's model as ``sample`` takes it."""

import math

from downwash.diagnose.report import final_band_option, final_model_name, final_outputs_option


def _result(model, effects, kept):
    return {"final": {"model": model, "effects": effects},
            "marginalised": {"effects": [{"effect": e} for e in kept]}}


def test_the_next_step_samples_what_the_final_answer_kept():
    """A candidate of marginal evidence the final answer kept stays in the model sampled next.

    The data-system nuisances are left to ``sample`` (it marginalises them with the
    record's priors); drifts kept or found give ``+bias``; nothing is named twice.
    """
    kept = ["unsteady-downwash", "time-delay", "alpha-vane-offset", "az-skew", "bias"]
    assert final_model_name(_result("quasi-steady", [], kept)) == \
        "quasi-steady+unsteady-downwash+bias"
    assert final_model_name(_result("quasi-steady+unsteady-downwash", ["unsteady-downwash"],
                                    ["unsteady-downwash", "time-delay"])) == \
        "quasi-steady+unsteady-downwash"
    assert final_model_name(_result("quasi-steady+alpha-vane-offset",
                                    ["alpha-vane-offset", "bias"], [])) == \
        "quasi-steady+alpha-vane-offset+bias"
    assert final_model_name({"final": {"model": "quasi-steady", "effects": []}}) == \
        "quasi-steady"


def test_the_console_names_the_marginalised_effects_without_an_empty_item(capsys):
    from downwash.cli.diagnose import _print_marginalised

    bias = {"effect": "bias", "parameters": {"drift_q": [1e-4, 1e-5]}}
    delay = {"effect": "time-delay", "parameters": {"time_delay": [0.004, 0.002]}}
    _print_marginalised({"effects": [bias]})
    _print_marginalised({"effects": [delay, bias]})
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["  marginalised: the drifts",
                     "  marginalised: time_delay = 0.004 +/- 0.002, the drifts"]


def test_the_next_step_samples_the_outputs_the_final_answer_was_fitted_to():
    """diagnose fits alpha, q and az; with speed-attitude sample would add the airspeed and
    theta channels (on a JSBSim 172P record, noise-free theta halved sample's Cm_delta_e sd
    against diagnose's answer), so the next step names the outputs."""
    d = {"final": {"model": "quasi-steady+speed-attitude", "effects": ["speed-attitude"]},
         "conditioning": {"outputs": ["alpha", "q", "az"]}}
    assert final_outputs_option(d) == " --outputs alpha,q,az"
    d["final"] = {"model": "quasi-steady+time-delay", "effects": ["time-delay"]}
    assert final_outputs_option(d) == ""
    d["conditioning"]["outputs"] = ["alpha", "q"]  # diagnose --outputs alpha,q
    assert final_outputs_option(d) == " --outputs alpha,q"


def test_the_next_step_samples_in_the_band_the_user_gave_diagnose():
    """sample chooses its own band (the records' suggestion) unless told: diagnose run with
    --band would otherwise hand on a posterior of another likelihood than its answer's."""
    d = {"conditioning": {"band": {"source": "user", "band_rad_s": [0.628, 27.0]}}}
    assert final_band_option(d) == " --band 0.628 27"
    d["conditioning"]["band"]["source"] = "suggested"
    assert final_band_option(d) == ""


def test_the_next_step_carries_a_band_the_coherence_narrowed():
    """Where diagnose's coherence rule took the band in from the input power's by a frequency
    of the record's grid, sample (input power alone) would fit frequencies the answer left
    out: the next step gives diagnose's band. Where both hold the same frequencies, it
    gives none."""
    from downwash.aircraft import SEED_TRUTH, builtin_aircraft
    from downwash.models import build_model
    from downwash.simulation import simulate
    from downwash.spectra import suggest_band
    from downwash.spectra.band import choose_band

    aircraft, flight = builtin_aircraft("seed")
    model = build_model("quasi-steady", aircraft, flight)
    noisy = {"alpha": 0.003, "q": 0.006, "az": 0.3}  # the doublet's coherence ends early
    record = simulate(model, SEED_TRUTH, input="doublet", seed=1, duration=20.0, noise=noisy)
    choice = choose_band([record])
    lo, hi = choice.band_rad_s
    assert suggest_band(record)[1] - hi > 2 * math.pi / record.duration  # sample's own is wider
    option = final_band_option({"conditioning": {"band": choice.to_json()}})
    assert option == f" --band {lo:.6g} {hi:.6g}"
    record = simulate(model, SEED_TRUTH, input="3211", seed=1, duration=20.0)
    choice = choose_band([record])
    assert choice.band_rad_s != tuple(suggest_band(record))  # 11.94 against 12: one harmonic
    assert final_band_option({"conditioning": {"band": choice.to_json()}}) == ""
