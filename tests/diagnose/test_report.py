"""The report's next step: the final answer's model as ``sample`` takes it."""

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
