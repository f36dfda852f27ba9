"""The input families: the Ds-optimal multisine and the multistep (pulses on a time grid)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from downwash.design.criterion import criterion, information_kernels, optimal_powers
from downwash.design.problem import LEAD_IN, DesignProblem
from downwash.errors import SettingsError
from downwash.records.inputs import relative_peak_factor
from downwash.spectra.fourier import finite_fourier_transform

__all__ = ["FLAT_SHARES", "NOMINAL_PEAK_FACTOR", "PHASE_STARTS", "STEP_GRID", "multistep",
           "multisine"]

NOMINAL_PEAK_FACTOR = 1.3
"""Relative peak factor assumed for a multisine's power budget before its phases are set."""


FLAT_SHARES = (0.0, 0.1, 0.25, 0.5)
"""Shares of a flat spectrum blended into the optimal multisine powers (the best is kept)."""


PHASE_STARTS = 4
"""Starts of the multisine's phase search (Schroeder's, then random): each is scored."""


STEP_GRID = 0.1
"""Time grid of the multistep switching times [s]."""


def multisine(problem: DesignProblem, kernels: np.ndarray) -> tuple[np.ndarray, str]:
    """The Ds-optimal multisine: powers, phases, zero start, scaled to the amplitude limit.

    The multisine is periodic over :attr:`DesignProblem.active` and zero in the
    tail after it; its powers are designed on that period's harmonics (as if the
    record ended there). A sparse optimum (few harmonics) has a high peak factor,
    so less power under the amplitude limit: the optimal powers are blended with
    a flat spectrum (shares :data:`FLAT_SHARES`). Two sets of harmonics are
    designed: from the period's second (the first lies below the record's
    lowest analysis frequency ``2 x 2 pi / T`` once the input is active for
    more than half the record), and from its first (in a short record, the
    only way to put power near the lowest analysis frequencies: the windowed
    sine's transform spreads into them). Each set's blends are given the low
    peak-factor phases of several starts (:func:`_low_peak_phase_sets`); the
    signal that, scaled to the limit, scores best on the record's own
    frequencies is kept (in a record that is not a whole number of the input's
    periods, phases change that spectrum too).
    """
    t = problem.time
    period = problem.active
    n = int(round(period / problem.dt)) + 1
    top = problem.top_rad_s
    rms = problem.amplitude_rad / (math.sqrt(2.0) * NOMINAL_PEAK_FACTOR)
    budget = 0.5 * period**2 * rms**2  # sum |U_k|^2 of a periodic multisine, |U_k| = a_k T/2
    best = (math.inf, None, None, None)
    for first in (2, 1):
        harmonics = 2 * math.pi * np.arange(first, int(top * period / (2 * math.pi)) + 1) / period
        optimum = optimal_powers(information_kernels(problem, harmonics), budget, problem)
        for flat in FLAT_SHARES:
            power = (1.0 - flat) * optimum + flat * budget / optimum.size
            keep = power > 0
            omega = harmonics[keep]
            amps = 2.0 * np.sqrt(power[keep]) / period
            for phases in _low_peak_phase_sets(t[:n], omega, amps):
                phases = _start_at_zero_crossing(t[:n], omega, amps, phases)
                u = np.zeros(t.size)
                u[:n] = np.cos(np.outer(t[:n], omega) + phases) @ amps
                u *= problem.amplitude_rad / np.max(np.abs(u))
                got = np.abs(finite_fourier_transform(u, problem.dt, problem.omega)) ** 2
                value = criterion(kernels, got, problem, gradient=False)[0]
                if value < best[0]:
                    best = (value, u, omega, power[keep] / power[keep].sum())
    _, u, omega, share = best
    words = ", ".join(f"{w:.3g} ({100 * s:.0f}%)" for w, s in zip(omega, share, strict=True)
                      if s >= 0.02)
    return u, (f"multisine of {omega.size} harmonics of 1/{period:g} s, {omega[0]:.3g}.."
               f"{omega[-1]:.3g} rad/s, then {t[-1] - period:g} s at trim; those with 2% of "
               f"the power or more [rad/s] (share): {words}")


def _low_peak_phase_sets(t: np.ndarray, omega: np.ndarray, amps: np.ndarray,
                         iterations: int = 150, starts: int = PHASE_STARTS
                         ) -> list[np.ndarray]:
    """Phases of a low relative peak factor, one set from each start (clipping iterations).

    The first start is Schroeder's (1970) phases for the given powers, the
    others are random (seeded: the design is deterministic). Each start's
    iterate of the lowest peak factor is returned.
    """
    cum = np.cumsum(amps**2) / np.sum(amps**2)
    schroeder = -2 * math.pi * np.cumsum(np.concatenate([[0.0], cum[:-1]]))
    rng = np.random.default_rng(0)
    angle = np.outer(t[:-1], omega)  # one period: the last sample repeats the first
    cos, sin = np.cos(angle), np.sin(angle)
    out = []
    for start in range(starts if omega.size > 1 else 1):
        phases = schroeder if start == 0 else rng.uniform(0, 2 * math.pi, omega.size)
        best, best_pf = phases, math.inf
        for _ in range(iterations if omega.size > 1 else 1):
            u = cos @ (amps * np.cos(phases)) - sin @ (amps * np.sin(phases))
            pf = relative_peak_factor(u)
            if pf < best_pf:
                best, best_pf = phases, pf
            limit = 0.9 * np.max(np.abs(u))
            clipped = np.clip(u, -limit, limit)
            phases = np.arctan2(-(clipped @ sin), clipped @ cos)
        out.append(best)
    return out


def _start_at_zero_crossing(t: np.ndarray, omega: np.ndarray, amps: np.ndarray,
                            phases: np.ndarray) -> np.ndarray:
    """Phases of the same signal shifted in time to start at an upward zero crossing."""
    fine = np.linspace(0.0, t[-1], 20 * t.size)
    u = np.cos(np.outer(fine, omega) + phases) @ amps
    up = np.flatnonzero((u[:-1] < 0) & (u[1:] >= 0))
    if up.size == 0:
        return phases
    i = up[0]
    tau = fine[i] - u[i] * (fine[i + 1] - fine[i]) / (u[i + 1] - u[i])
    return phases + omega * tau


def _square(t: np.ndarray, amplitude: float, widths: Sequence[int],
            grid: float = STEP_GRID) -> np.ndarray:
    """``+-amplitude`` pulses of ``widths`` grid steps from the lead-in, signs alternating."""
    edges = LEAD_IN + grid * np.concatenate([[0], np.cumsum(widths)])
    seg = np.searchsorted(edges - 1e-9, t, side="right")
    levels = np.concatenate([[0.0], np.resize([1.0, -1.0], len(widths)), [0.0]])
    return amplitude * levels[seg]


def multistep(problem: DesignProblem, kernels: np.ndarray, grid: float = STEP_GRID
              ) -> tuple[np.ndarray, str]:
    """Local search over pulse widths (on a time grid) from the best 3-2-1-1 of any unit width.

    ``grid`` [s] is the time grid of the switching times: 0.1 s for an input a
    computer injects, 0.5 s or more for one a pilot flies by the clock.
    """
    t = problem.time
    if not (math.isfinite(grid) and grid >= problem.dt * (1 - 1e-9)):
        raise SettingsError(f"step grid {grid:g} s: must be at least the sample interval "
                            f"{problem.dt:g} s")
    room = int((problem.active - LEAD_IN) / grid + 1e-9)
    if room < 7:
        raise SettingsError(f"step grid {grid:g} s: a 3-2-1-1 of it (7 grid steps) does not "
                            f"fit in the {problem.active - LEAD_IN:.3g} s the input may use")

    cells = _cell_transforms(t, problem.dt, problem.omega, grid, room)
    # real and imaginary parts apart: a real vector times a complex matrix is 25x slower
    cells_re, cells_im = np.ascontiguousarray(cells.real), np.ascontiguousarray(cells.imag)

    def cost(widths):
        if min(widths) < 1 or sum(widths) > room:
            return math.inf
        levels = np.zeros(room)
        levels[:sum(widths)] = np.repeat(np.resize([1.0, -1.0], len(widths)), widths)
        power = problem.amplitude_rad**2 * ((levels @ cells_re) ** 2 + (levels @ cells_im) ** 2)
        return criterion(kernels, power, problem, gradient=False)[0]

    starts = [[3 * k, 2 * k, k, k] for k in range(1, room // 7 + 1)]
    widths = min(starts, key=cost)
    best = cost(widths)
    for _ in range(60):
        moves = _moves(widths)
        scored = [(cost(m), m) for m in moves]
        value, move = min(scored, key=lambda x: x[0])
        if value >= best - 1e-6:
            break
        best, widths = value, move
    u = _square(t, problem.amplitude_rad, widths, grid)
    words = ", ".join(f"{grid * w:.3g}" for w in widths)
    return u, (f"multistep of {len(widths)} pulses from {LEAD_IN:g} s on a {grid:g} s grid, "
               f"alternating +-{np.rad2deg(problem.amplitude_rad):.3g} deg, widths [s]: {words}")


def _cell_transforms(t: np.ndarray, dt: float, omega: np.ndarray, grid: float,
                     room: int) -> np.ndarray:
    """Finite Fourier transforms of each grid cell's unit pulse, ``(room, n_freq)``.

    A pulse train is a sum of cells times their levels, so its transform is
    the same sum of these (the samples of each cell as :func:`_square` assigns them).
    """
    edges = LEAD_IN + grid * np.arange(room + 1)
    seg = np.searchsorted(edges - 1e-9, t, side="right")
    cells = np.zeros((room, t.size))
    inside = (seg >= 1) & (seg <= room)
    cells[seg[inside] - 1, np.flatnonzero(inside)] = 1.0
    return finite_fourier_transform(cells, dt, omega)


def _moves(widths: list[int]) -> list[list[int]]:
    """Neighbours of a pulse train: widen or narrow a pulse, split, merge, add at the end."""
    out = []
    for i in range(len(widths)):
        for d in (-2, -1, 1, 2):
            out.append(widths[:i] + [widths[i] + d] + widths[i + 1:])
        if widths[i] >= 3:
            a = widths[i] // 3
            out.append(widths[:i] + [widths[i] - 2 * a, a, a] + widths[i + 1:])
        if 0 < i < len(widths) - 1:
            out.append(widths[:i - 1] + [widths[i - 1] + widths[i] + widths[i + 1]]
                       + widths[i + 2:])
    for w in (1, 2, 3, 5):
        out.append([*widths, w])
    if len(widths) > 1:
        out.append(widths[:-1])
    return out
