"""A sampling run killed with SIGKILL resumes to the same chain, bit for bit."""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from downwash.cli.common import EXIT_NOT_CONVERGED
from downwash.results import load_result

PRIORS = __import__("pathlib").Path(__file__).resolve().parents[2] / "priors"


def _cli(*args):
    return [sys.executable, "-m", "downwash.cli", *map(str, args)]


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    d = tmp_path_factory.mktemp("resume")
    rec = d / "rec.csv"
    subprocess.run(_cli("simulate", "--out", rec, "--input", "3211", "--seed", "2"),
                   check=True, capture_output=True)
    return rec


def _sample(record, out, *extra):
    return _cli("sample", record, "--model", "unsteady-downwash", "--prior",
                PRIORS / "seed-fixed-product.toml", "--out", out, "--steps", "2400",
                "--check-every", "200", "--seed", "7", "--quiet", *extra)


def _chain(path):
    with h5py.File(path, "r") as f:
        n = int(f.attrs["committed"])
        return f["chain"][:n], f["log_prob"][:n]


@pytest.mark.slow
def test_killed_run_resumes_to_identical_chain(record, tmp_path):
    ref = tmp_path / "ref.nc"
    t0 = time.perf_counter()
    subprocess.run(_sample(record, ref), check=True, capture_output=True)
    duration = time.perf_counter() - t0
    ref_chain, ref_lp = _chain(tmp_path / "ref.checkpoint.h5")
    ref_draws = load_result(ref)["posterior"].sizes["draw"]
    rng = np.random.default_rng(20261213)
    resumed = 0
    for trial in range(3):
        out = tmp_path / f"run{trial}.nc"
        proc = subprocess.Popen(_sample(record, out), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.35, 0.9) * duration)
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if out.exists():
            # The result is written atomically, so a kill between the write and the
            # exit leaves a complete file; never a half-written one.
            tree = load_result(out)
            assert tree["posterior"].sizes["draw"] == ref_draws
        else:  # killed before the result was written: resume from the checkpoint
            done = subprocess.run(_sample(record, out, "--resume"), capture_output=True,
                                  text=True)
            assert done.returncode == 0, done.stderr
            resumed += 1
        chain, lp = _chain(tmp_path / f"run{trial}.checkpoint.h5")
        assert np.array_equal(chain, ref_chain)
        assert np.array_equal(lp, ref_lp)
    assert resumed >= 1


def test_corrupt_checkpoint_is_reported(record, tmp_path):
    out = tmp_path / "c.nc"
    cmd = _cli("sample", record, "--model", "unsteady-downwash", "--prior",
               PRIORS / "seed-fixed-product.toml", "--out", out, "--steps", "400",
               "--check-every", "200", "--seed", "7", "--quiet")
    assert subprocess.run(cmd, capture_output=True).returncode in (0, EXIT_NOT_CONVERGED)
    ckpt = tmp_path / "c.checkpoint.h5"
    # flip bytes inside the committed chain
    with h5py.File(ckpt, "r+") as f:
        f["chain"][5, 0, 0] += 1e-3
    out.unlink()
    bad = subprocess.run([*cmd, "--resume"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert "checksum" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    # truncated file
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 3])
    bad = subprocess.run([*cmd, "--resume"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert "checkpoint" in bad.stderr and "Traceback" not in bad.stderr


def test_existing_checkpoint_needs_resume_or_overwrite(record, tmp_path):
    out = tmp_path / "d.nc"
    cmd = _cli("sample", record, "--model", "unsteady-downwash", "--prior",
               PRIORS / "seed-fixed-product.toml", "--out", out, "--steps", "200",
               "--check-every", "100", "--quiet")
    assert subprocess.run(cmd, capture_output=True).returncode in (0, EXIT_NOT_CONVERGED)
    out.unlink()
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume" in again.stderr and "--overwrite" in again.stderr
    forced = subprocess.run([*cmd, "--overwrite"], capture_output=True, text=True)
    assert forced.returncode in (0, EXIT_NOT_CONVERGED), forced.stderr


def test_sampler_is_model_blind_and_resumes_in_process(tmp_path):
    """run_sampler on a plain callable; the Checkpoint backend resumes to the same chain."""
    import emcee

    from downwash.errors import CheckpointError
    from downwash.posterior import Checkpoint, run_sampler

    def log_prob(x):  # a vectorised Gaussian: (W, D) -> (W, 1 + 1 blob)
        lp = -0.5 * np.sum(x**2, axis=1)
        return np.stack([lp, 2 * lp], axis=1)

    start = 0.1 * np.random.default_rng(0).standard_normal((8, 2))
    opts = dict(names=("a", "b"), seed=3, blob_names=("twice",), check_every=50,
                tau_factor=1e9)
    ref = run_sampler(log_prob, start, max_steps=200, **opts)
    assert issubclass(Checkpoint, emcee.backends.Backend)
    np.testing.assert_array_equal(ref.blob("twice"), 2 * ref.log_prob)
    path = tmp_path / "c.h5"
    run_sampler(log_prob, start, max_steps=120, checkpoint=path, fingerprint="x", **opts)
    with h5py.File(path, "r") as f:  # whole blocks only: 50, 100 and the last 20
        assert list(f["block_ends"][:]) == [50, 100, 120] and f.attrs["committed"] == 120
    done = run_sampler(log_prob, start, max_steps=200, checkpoint=path, fingerprint="x",
                       resume=True, **opts)
    assert done.resumed_at == 120
    for a, b in ((done.chain, ref.chain), (done.log_prob, ref.log_prob),
                 (done.blobs, ref.blobs), (done.accepted, ref.accepted)):
        assert np.array_equal(a, b)
    with pytest.raises(CheckpointError, match="different run"):
        run_sampler(log_prob, start, max_steps=200, checkpoint=path, fingerprint="y",
                    resume=True, **opts)


def test_an_unconverged_run_says_the_command_that_continues_it(record, tmp_path):
    """After a run that ends unconverged, its result exists; the printed command resumes the
    chain (``--resume`` replaced that result with a one-line error before) and doubles
    ``--steps``."""
    import shlex

    out = tmp_path / "short.nc"
    cmd = _cli("sample", record, "--model", "unsteady-downwash", "--prior",
               PRIORS / "seed-fixed-product.toml", "--out", out, "--steps", "60",
               "--check-every", "30", "--quiet")
    first = subprocess.run(cmd, capture_output=True, text=True)
    assert first.returncode == EXIT_NOT_CONVERGED, first.stderr
    line = next(w for w in first.stderr.splitlines() if "continue the chain with" in w)
    typed = line.split("continue the chain with ", 1)[1].rsplit(", or read it", 1)[0]
    words = shlex.split(typed)
    assert words[0] == "downwash" and "--resume" in words and "--overwrite" not in words
    assert words[words.index("--steps") + 1] == "120"
    again = subprocess.run([sys.executable, "-m", "downwash.cli", *words[1:]],
                           capture_output=True, text=True)
    assert again.returncode in (0, EXIT_NOT_CONVERGED), again.stderr
    chain, _ = _chain(tmp_path / "short.checkpoint.h5")
    assert chain.shape[0] > 60  # continued, not restarted
    assert load_result(out).posterior.sizes["draw"] > 0
