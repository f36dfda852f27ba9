"""A model bound to a frequency grid: :class:`PreparedModel` and the likelihood's hot path.

:class:`PreparedModel` computes frequency-only quantities once per grid and
evaluates batches of parameter vectors: :meth:`PreparedModel.response` and
:meth:`PreparedModel.end_columns` (the plain algorithm, used by predictions)
and :meth:`PreparedModel.response_columns` (the columns of the likelihood's
hot path: one matrix product for the base and the linear effects, work arrays
kept between calls). :class:`RationalSums` (from
:meth:`PreparedModel.rational_sums`) gives the likelihood's inner products of
those columns without forming them, for models whose effects are all linear
in their parameters. Arrays are indexed ``[..., output, input, frequency]``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from downwash.errors import ModelError
from downwash.models.terms import Terms

if TYPE_CHECKING:  # the model module imports this one
    from downwash.models.base import ShortPeriodModel

__all__ = ["PreparedModel", "RationalSums"]


class PreparedModel:
    """A model bound to a frequency grid: call it with parameter batches.

    Frequency-only quantities (the exponential integral of the vortex-system
    downwash, delay phasors, ``j omega``) are computed once here.
    """

    #: end states the likelihood profiles (alpha(T), q(T); more for the four-state model)
    n_end_states = 2

    def __init__(self, model: ShortPeriodModel, omega: np.ndarray) -> None:
        self._prepare_grid(model, omega)
        # response_columns: state rows (alpha, q[, az]) and the outputs' rows among them;
        # the rest of its set-up is made on its first call (_set_up_hot_path)
        state_rows = ("alpha", "q", "az") if "az" in model.outputs else ("alpha", "q")
        self._state_rows = state_rows
        self._output_rows = tuple(state_rows.index(o) for o in model.outputs)
        self._scratch: dict[tuple[int, int], dict] = {}
        self._hot_path_ready = False

    def _prepare_grid(self, model: ShortPeriodModel, omega: np.ndarray) -> None:
        """The grid and the effects' frequency-only parts (every prepared model's start)."""
        omega = np.asarray(omega, dtype=float)
        if omega.ndim != 1 or omega.size == 0 or not np.all(np.isfinite(omega)):
            raise ModelError("omega must be a non-empty 1-D array of finite frequencies [rad/s]")
        self.model = model
        self.omega = omega
        self.jw = 1j * omega
        self._pre = [e.prepare(omega) for e in model.effects]
        self._phase_cache: dict[float, np.ndarray] = {}
        index = {n: i for i, n in enumerate(model.parameter_names)}
        self._effect_index = [[index[p] for p in e.parameters] for e in model.effects]
        self._all_effects = list(zip(model.effects, self._pre, self._effect_index, strict=True))

    def _set_up_hot_path(self) -> None:
        """What :meth:`response_columns` needs beyond the grid, made once."""
        self._base_scale = self.model.base_scale
        self._ujw = self.model.flight.airspeed * self.jw
        folded = self._linear_effects()
        self._folded_effects = [self._all_effects[i] for i in sorted(folded)]
        self._runtime_effects = [e for i, e in enumerate(self._all_effects) if i not in folded]
        self._build_product_rows([f for i in sorted(folded) for f in folded[i]])
        self._hot_path_ready = True

    @property
    def n_outputs(self) -> int:
        """Number of outputs."""
        return len(self.model.outputs)

    def terms(self, theta: np.ndarray) -> Terms:
        """Coefficients at every frequency for a batch ``theta`` of shape (batch, n_params)."""
        # base terms of theta[:, None, :] are the (batch, 1) columns directly
        terms = Terms(**self.model.base_terms(theta[:, None, :]))
        for effect, pre, idx in self._all_effects:
            effect.apply(terms, [theta[:, i:i + 1] for i in idx], pre, self.jw)
        return terms

    def _hot_terms(self, theta: np.ndarray, ws: dict) -> tuple[Terms, np.ndarray | None]:
        """:meth:`terms` for :meth:`response_columns`, and its array of base factors.

        The base columns are views of ``ws["base"]`` (Za ... Md, ones, the
        parameters of the folded effects), overwritten by the next call, and the
        folded effects are left out (their terms come from the product in
        :meth:`_fill_columns`). The array is ``None`` where an effect replaced one
        of the base columns; the folded effects are then applied too.
        """
        base, cols = ws["base"], ws["cols"]
        np.multiply(theta[:, :6], self._base_scale, out=base[:, :6])  # as base_terms
        terms = Terms(*cols)
        for effect, pre, idx in self._runtime_effects:
            effect.apply(terms, [theta[:, i:i + 1] for i in idx], pre, self.jw)
        if not (terms.Za is cols[0] and terms.Zq is cols[1] and terms.Zd is cols[2]
                and terms.Ma is cols[3] and terms.Mq is cols[4] and terms.Md is cols[5]):
            base = None
            for effect, pre, idx in self._folded_effects:
                effect.apply(terms, [theta[:, i:i + 1] for i in idx], pre, self.jw)
        elif self._fold_columns is not None:
            base[:, 7:] = theta[:, self._fold_columns]
        return terms, base

    def _linear_effects(self) -> dict[int, list[tuple[int, np.ndarray, np.ndarray]]]:
        """Effects whose only terms are ``dZa`` and ``dMa``, linear in their parameters.

        Such an effect (the vortex and lag downwash, ``alpha-dot``) says so with
        :meth:`downwash.models.effects.Effect.linear_terms` and is folded into the matrix
        product of :meth:`_fill_columns` instead of being applied per call; every
        other effect is applied per call, as in :meth:`terms`.

        Returns
        -------
        dict
            Effect index -> ``[(theta column, F_dZa, F_dMa)]``, one per parameter,
            each ``F`` of shape ``(n_freq,)``.
        """
        shape = self.omega.shape
        out = {}
        for k, (effect, pre, idx) in enumerate(self._all_effects):
            pairs = effect.linear_terms(pre)
            if pairs is None:
                continue
            out[k] = [(i, *(np.broadcast_to(np.asarray(f, dtype=complex), shape).copy()
                            for f in pair)) for i, pair in zip(idx, pairs, strict=True)]
        return out

    def _build_product_rows(self, folded: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        """Frequency rows and per-walker factors of the matrix product of the hot path.

        The product rows a11 (``j w - Za - dZa``, before the other effects),
        ``a22 = j w - Mq``, ``a12 = 1 + Zq``, ``ma = Ma + dMa``, ``zu = Zd U``,
        ``mu = Md U`` (U the input) and, with ``az`` among the outputs, the
        numerators of its end columns ``n1 = V (j w a22 - ma)``, ``n2 = V (j w a12
        - a11)`` (V the airspeed) are sums over frequency rows ``j omega, 1, U,
        (j omega)^2`` and the ``dZa``, ``dMa`` rows of the folded effects, with
        factors taken from ``(Za, Zq, Zd, Ma, Mq, Md, 1, folded parameters)`` by
        the matrix ``_coef_map``: ``coef[b, r, k] = sum_j base[b, j]
        _coef_map[j, K r + k]``.
        """
        nf = self.omega.size
        v = self.model.flight.airspeed
        az = len(self._state_rows) == 3
        rows = [self.jw, np.ones(nf, complex), np.zeros(nf, complex)]
        if az:
            rows.append(self.jw * self.jw)
        into = []  # (base column, product row, frequency row, sign)
        columns = [col for col, _, _ in folded]  # of theta, into base[:, 7:]
        self._fold_columns = columns or None
        if columns and columns == list(range(columns[0], columns[0] + len(columns))):
            self._fold_columns = slice(columns[0], columns[0] + len(columns))
        for j, (_, f_za, f_ma) in enumerate(folded):
            for f, r, sign, r_n, sign_n in ((f_za, 0, -1.0, 7, v), (f_ma, 3, 1.0, 6, -v)):
                if np.any(f != 0):  # dZa into a11 and n2, dMa into ma and n1
                    into.append((7 + j, r, len(rows), sign))
                    if az:
                        into.append((7 + j, r_n, len(rows), sign_n))
                    rows.append(f)
        n_rows = len(rows)
        coef = np.zeros((7 + len(folded), (8 if az else 6) * n_rows))
        at = [(6, 0, 0, 1.0), (0, 0, 1, -1.0),  # a11 = j w - Za
              (6, 1, 0, 1.0), (4, 1, 1, -1.0),  # a22 = j w - Mq
              (6, 2, 1, 1.0), (1, 2, 1, 1.0),  # a12 = 1 + Zq
              (3, 3, 1, 1.0),  # ma = Ma
              (2, 4, 2, 1.0), (5, 5, 2, 1.0),  # zu = Zd U, mu = Md U
              *into]
        if az:
            at += [(6, 6, 3, v), (4, 6, 0, -v), (3, 6, 1, -v),  # n1 = V (j w (j w - Mq) - Ma)
                   (1, 7, 0, v), (0, 7, 1, v)]  # n2 = V (j w Zq + Za)
        for col, r, k, value in at:
            coef[col, n_rows * r + k] = value
        self._product_rows = np.stack(rows)
        self._coef_map = coef
        self._coef_map_no_za = coef.copy()
        self._coef_map_no_za[0, 1] = 0.0  # Za enters with za_factor, element by element
        if az:
            self._coef_map_no_za[0, 7 * n_rows + 1] = 0.0

    def check(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` as a float array, checked to have the model's number of parameters.

        Raises
        ------
        ModelError
            If the last axis is not ``n_params`` long.
        """
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1:] != (self.model.n_params,):
            raise ModelError(
                f"theta has {theta.shape[-1] if theta.ndim else 0} parameters, model "
                f"{self.model.name!r} has {self.model.n_params}: {self.model.parameter_names}")
        return theta

    def _outputs(self, t: Terms, alpha, q, alpha_dot_extra=None, qdot_extra=None
                 ) -> np.ndarray:
        """Stack the measured outputs from state transforms, ``(batch, n_out, n_freq)``."""
        jw = self.jw
        shape = np.broadcast_shapes(np.shape(alpha), np.shape(q))
        out = np.empty((shape[0], len(self.model.outputs), shape[-1]), dtype=complex)
        vane = not _is_zero(t.alpha_q)
        accel = not _is_zero(t.az_qdot)
        for i, name in enumerate(self.model.outputs):
            if name == "alpha":
                out[:, i] = alpha + t.alpha_q * q if vane else alpha
            elif name == "q":
                out[:, i] = q
            else:
                az = jw * alpha - q
                if alpha_dot_extra is not None:
                    az = az + alpha_dot_extra
                az = self.model.flight.airspeed * az
                if accel:
                    qdot = jw * q if qdot_extra is None else jw * q + qdot_extra
                    az = az + t.az_qdot * qdot
                out[:, i] = az
        return out

    def _solve(self, theta: np.ndarray):
        t = self.terms(theta)
        jw = self.jw
        za = t.Za if _is_one(t.za_factor) else t.Za * t.za_factor
        if not _is_zero(t.dZa):
            za = za + t.dZa
        ma = t.Ma if _is_zero(t.dMa) else t.Ma + t.dMa
        a11 = jw - za
        a22 = jw - t.Mq
        a12 = 1.0 + t.Zq
        inv_det = 1.0 / (a11 * a22 - a12 * ma)
        return t, a11, a22, a12, ma, inv_det

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """Frequency response, shape ``(..., n_outputs, 1, n_freq)``."""
        theta = self.check(theta)
        lead = theta.shape[:-1]
        h = self.response(theta.reshape(-1, self.model.n_params))
        return h.reshape(*lead, self.n_outputs, 1, self.omega.size)

    def response(self, theta: np.ndarray) -> np.ndarray:
        """Single-input response of a batch, ``(batch, n_params) -> (batch, n_out, n_freq)``.

        The array is newly allocated and contiguous (callers may work in place).
        """
        t, a11, a22, a12, ma, inv_det = self._solve(theta)
        gain = inv_det if _is_one(t.u_gain) else t.u_gain * inv_det
        return self._outputs(t, (a22 * t.Zd + a12 * t.Md) * gain, (a11 * t.Md + ma * t.Zd) * gain)

    def response_with_end_basis(self, theta: np.ndarray, duration: float
                                ) -> tuple[np.ndarray, np.ndarray]:
        """Frequency response and the output response to the end states.

        A finite Fourier transform over ``[0, T]`` of a maneuver that ends at
        states ``x(T) = [alpha(T), q(T)]`` (and starts at zero) obeys
        ``j w X + x(T) exp(-j w T) = A X + B U``. The second array maps
        ``x(T)`` to the outputs' transforms.

        Parameters
        ----------
        theta : ndarray
            Shape ``(batch, n_params)``.
        duration : float
            Record length T [s].

        Returns
        -------
        H : ndarray
            Shape ``(batch, n_outputs, n_freq)`` (single input).
        E : ndarray
            Shape ``(batch, n_outputs, 2, n_freq)``: columns for alpha(T), q(T).
        """
        h, e_alpha, e_q = self.end_columns(theta, duration)
        return h, np.stack([e_alpha, e_q], axis=-2)

    def end_columns(self, theta: np.ndarray, duration: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`response_with_end_basis`, with the two end columns apart.

        Returns
        -------
        H, E_alpha, E_q : ndarray
            Each of shape ``(batch, n_outputs, n_freq)``, contiguous.
        """
        theta = self.check(theta)
        t, a11, a22, a12, ma, inv_det = self._solve(theta)
        gain = t.u_gain * inv_det
        h = self._outputs(t, (a22 * t.Zd + a12 * t.Md) * gain, (a11 * t.Md + ma * t.Zd) * gain)
        phase = self.end_phase(duration)
        c = -phase * inv_det
        e_alpha = self._outputs(t, c * a22, c * ma, alpha_dot_extra=phase)
        e_q = self._outputs(t, c * a12, c * a11, qdot_extra=phase)
        return h, e_alpha, e_q

    def response_columns(self, theta: np.ndarray, input_spectrum: np.ndarray, *,
                         end_columns: bool = True, out: np.ndarray | None = None
                         ) -> np.ndarray:
        """Output response to an input spectrum and to the end states, in one array.

        The hot path of :meth:`downwash.likelihood.SpectrumLikelihood.residual_sums`:
        the quantities of :meth:`end_columns`, with the input applied, written into
        one array whose columns are contiguous blocks, and with every temporary of
        size batch x frequencies kept between calls (no allocation of that size
        per call when ``out`` is given).

        Parameters
        ----------
        theta : ndarray
            Shape ``(batch, n_params)``.
        input_spectrum : ndarray
            Complex, shape ``(n_freq,)``; column 0 is the response to it.
        end_columns : bool
            Also compute the two end columns.
        out : ndarray, optional
            Complex, C-contiguous, shape ``(n_outputs, n_cols, batch, n_freq)``
            (``n_cols`` 3 with end columns, else 1), to be filled.

        Returns
        -------
        ndarray
            Shape ``(batch, n_outputs, n_cols, n_freq)``: a transposed view of
            ``out`` (memory order output, column, batch, frequency). Column 0 is
            ``H * input_spectrum``. Columns 1 and 2 are ``E_alpha`` and ``E_q`` of
            :meth:`end_columns` divided by their common factor ``-exp(-j omega T)``,
            which makes them independent of the record length T. A caller that
            multiplies its data and input by ``exp(+j omega T)`` instead gets the
            same real inner products (the factor has modulus one).

        Notes
        -----
        With ``e = 1/det`` the end columns of the states are ``e [a22, ma]`` and
        ``e [a12, a11]``, those of ``az`` ``e n1`` and ``e n2`` with
        ``n1 = V (j w a22 - ma)``, ``n2 = V (j w a12 - a11)`` (V the airspeed),
        and the response is ``Zd' * E_alpha + Md' * E_q`` on every output with
        ``Zd' = Zd u_gain U``, ``Md' = Md u_gain U`` (U the input spectrum): the
        outputs are linear in the states, so the alpha-vane and accelerometer
        terms are applied to the two end columns first and carried over. What is
        not linear in the states (the ``exp(-j omega T)`` terms of the transformed
        derivatives in ``az``) is added to the end columns afterwards. The
        coefficients that are sums of frequency rows with real factors per walker
        (those of the base model and of the effects found linear by
        :meth:`_linear_effects`) come from one matrix product
        (:meth:`_build_product_rows`); every other effect is applied per call. The
        set-up is made on the first call; the work arrays are kept per batch size
        and taken out of the cache while in use, so concurrent calls (threads) do
        not share them; they must not share ``out`` either.
        """
        theta = self.check(theta)
        if not self._hot_path_ready:
            self._set_up_hot_path()
        nb, nf = theta.shape[0], self.omega.size
        n_col = 3 if end_columns else 1
        shape = (self.n_outputs, n_col, nb, nf)
        if out is None:
            out = np.empty(shape, dtype=complex)
        elif out.shape != shape or out.dtype != complex or not out.flags.c_contiguous:
            raise ModelError(f"out must be a C-contiguous complex array of shape {shape}")
        if nb == 0:
            return out.transpose(2, 0, 1, 3)
        key = (nb, n_col)
        ws = self._scratch.pop(key, None)
        if ws is None:
            ws = self._new_scratch(nb, end_columns)
        try:
            x = ws["x"] if ws["x"] is not None else out
            if ws["x_of"] is not x:  # views of the state rows, made once per array
                ws["x_of"], ws["xv"] = x, self._row_views(x, end_columns)
            t, base = self._hot_terms(theta, ws)
            ws["basis"][2] = input_spectrum
            self._fill_columns(t, base, input_spectrum, ws, end_columns)
            if ws["x"] is not None:  # outputs other than alpha, q[, az]: pick the rows
                np.take(x, self._output_rows, axis=0, out=out)
        finally:
            self._scratch[key] = ws
        return out.transpose(2, 0, 1, 3)

    def _new_scratch(self, nb: int, end_columns: bool) -> dict:
        """Work arrays of :meth:`response_columns` for a batch of ``nb``.

        ``work``: 10 complex rows ``(nb, n_freq)``, named in ``rows``; ``base``: the
        array of Za, Zq, Zd, Ma, Mq, Md, ones and the folded effects' parameters,
        with ``cols`` the ``(nb, 1)`` views of the first six; ``coef``: the
        per-walker factors of the frequency rows ``basis`` (the input set per
        call), ``base @ maps[0]``; ``x``: the state rows when the outputs are not
        alpha, q[, az] in that order (else the caller's array is filled).
        """
        nf = self.omega.size
        n_state = len(self._state_rows)
        n_prod = 8 if end_columns and n_state == 3 else 6  # with n1, n2 of az
        work = np.empty((10, nb, nf), complex)
        base = np.ones((nb, self._coef_map.shape[0]))
        coef = np.empty((nb, n_prod, len(self._product_rows)))
        direct = self._output_rows == tuple(range(n_state))
        k = n_prod * len(self._product_rows)
        return {
            "work": work,
            "rows": tuple(work),  # a11, a22, a12, ma, zu, mu, n1, n2, det, tmp
            "tmp_end": work[:n_state], "tmp_one": work[9:10],
            "products": work[:n_prod].view(float),  # (n_prod, nb, 2 nf)
            "maps": (self._coef_map[:, :k], self._coef_map_no_za[:, :k]),
            "base": base, "cols": [base[:, i:i + 1] for i in range(6)],
            "coef": coef.reshape(nb, -1), "coef_rows": coef.transpose(1, 0, 2),
            "basis": self._product_rows.copy(),
            "x": None if direct else np.empty((n_state, 3 if end_columns else 1, nb, nf),
                                              complex),
            "x_of": None, "xv": None,
        }

    @staticmethod
    def _row_views(x: np.ndarray, end_columns: bool) -> dict:
        """Views of the state rows ``x`` (alpha, q[, az]) that :meth:`_fill_columns` writes."""
        lin = slice(1, 3) if end_columns else slice(0, 1)
        views = {"lin": [x[r, lin] for r in range(x.shape[0])],
                 "h": [x[r, 0] for r in range(x.shape[0])]}
        if end_columns:
            views["e"] = [[x[0, 1], x[0, 2]], [x[1, 1], x[1, 2]]]
            views["cols"] = [x[:, 0], x[:, 1], x[:, 2]]
            views["az_ends"] = [x[2, 1], x[2, 2]] if x.shape[0] == 3 else None
        return views

    def _fill_columns(self, t: Terms, base: np.ndarray | None, input_spectrum: np.ndarray,
                      ws: dict, end_columns: bool) -> None:
        """Body of :meth:`response_columns`: fill the state rows (alpha, q[, az]).

        ``base`` is the array of Za ... Md, ones and the folded effects' parameters
        (:meth:`_new_scratch`), or ``None`` where an effect replaced one of the
        first six. Three steps: the rows of the 2x2 system and its inverse
        determinant (:meth:`_system_rows`), the state columns
        (:meth:`_end_state_columns` or :meth:`_input_state_rows`), the measured
        outputs (:meth:`_measured_rows`).
        """
        zf_one = not isinstance(t.za_factor, np.ndarray) and t.za_factor == 1
        dza = isinstance(t.dZa, np.ndarray) or t.dZa != 0
        dma = isinstance(t.dMa, np.ndarray) or t.dMa != 0
        inv = self._system_rows(t, base, input_spectrum, ws, zf_one, dza, dma)
        accel = isinstance(t.az_qdot, np.ndarray) or t.az_qdot != 0
        if end_columns:
            self._end_state_columns(t, ws, inv, accel,
                                    base is None or not zf_one or dza or dma)
            tmp = ws["tmp_end"]  # rows a11, a22[, a12], no longer needed
        else:
            self._input_state_rows(ws, inv)
            tmp = ws["tmp_one"]
        self._measured_rows(t, ws, tmp, accel, end_columns)

    def _system_rows(self, t: Terms, base: np.ndarray | None, input_spectrum: np.ndarray,
                     ws: dict, zf_one: bool, dza: bool, dma: bool) -> np.ndarray:
        """Rows a11, a22, a12, ma, zu, mu (and n1, n2) of the 2x2 system; its 1/det."""
        jw = self.jw
        a11, a22, a12, ma, zu, mu, n1, n2, det, tmp = ws["rows"]
        if base is not None:
            # the coefficients that are sums of frequency rows (j omega, 1, input and
            # the folded effects' terms) with real factors per walker: two products
            # (see _build_product_rows)
            np.matmul(base, ws["maps"][0 if zf_one else 1], out=ws["coef"])
            np.matmul(ws["coef_rows"], ws["basis"].view(float), out=ws["products"])
        else:  # an effect replaced a base coefficient: the same, element by element
            np.subtract(jw, t.Za if zf_one else 0.0, out=a11)
            np.subtract(jw, t.Mq, out=a22)
            np.add(t.Zq, 1.0, out=a12)
            np.multiply(t.Ma, 1.0, out=ma)
            np.multiply(t.Zd, input_spectrum, out=zu)
            np.multiply(t.Md, input_spectrum, out=mu)
        if not zf_one:
            np.multiply(t.Za, t.za_factor, out=tmp)
            a11 -= tmp
        if dza:
            a11 -= t.dZa
        if dma:
            ma += t.dMa
        np.multiply(a11, a22, out=det)
        np.multiply(a12, ma, out=tmp)
        det -= tmp
        inv = np.reciprocal(det, out=det)
        if isinstance(t.u_gain, np.ndarray) or t.u_gain != 1:
            zu *= t.u_gain
            mu *= t.u_gain
        return inv

    def _end_state_columns(self, t: Terms, ws: dict, inv: np.ndarray, accel: bool,
                           elementwise: bool) -> None:
        """The end columns E_alpha, E_q of the states (and of az, with ``n1``, ``n2``).

        ``elementwise``: ``n1``, ``n2`` were not made by the matrix product.
        """
        jw = self.jw
        a11, a22, a12, ma, zu, mu, n1, n2, det, tmp = ws["rows"]
        xv = ws["xv"]
        airspeed = self.model.flight.airspeed
        (e0a, e0q), (e1a, e1q) = xv["e"]
        np.multiply(inv, a22, out=e0a)
        np.multiply(inv, a12, out=e0q)
        np.multiply(inv, ma, out=e1a)
        np.multiply(inv, a11, out=e1q)
        if len(xv["lin"]) == 3:  # az of the end columns: e * n1, e * n2
            if elementwise:  # n1, n2 element-wise
                np.multiply(a22, self._ujw, out=n1)
                np.multiply(ma, airspeed, out=tmp)
                n1 -= tmp
                np.multiply(a12, self._ujw, out=n2)
                np.multiply(a11, airspeed, out=tmp)
                n2 -= tmp
            if accel:  # + az_qdot j w q
                for n, q_state in ((n1, ma), (n2, a11)):
                    np.multiply(q_state, jw, out=tmp)
                    tmp *= t.az_qdot
                    n += tmp
            az_alpha, az_q = xv["az_ends"]
            np.multiply(inv, n1, out=az_alpha)
            np.multiply(inv, n2, out=az_q)

    @staticmethod
    def _input_state_rows(ws: dict, inv: np.ndarray) -> None:
        """The states' response to the input (no end columns): rows alpha and q."""
        a11, a22, a12, ma, zu, mu, n1, n2, det, tmp = ws["rows"]
        h_alpha, h_q = ws["xv"]["h"][:2]
        np.multiply(a22, zu, out=h_alpha)
        np.multiply(a12, mu, out=tmp)
        h_alpha += tmp
        h_alpha *= inv
        np.multiply(a11, mu, out=h_q)
        np.multiply(ma, zu, out=tmp)
        h_q += tmp
        h_q *= inv

    def _measured_rows(self, t: Terms, ws: dict, tmp: np.ndarray, accel: bool,
                       end_columns: bool) -> None:
        """From the states to the measured outputs: az, the vane term, the response."""
        jw = self.jw
        zu, mu = ws["rows"][4:6]
        xv = ws["xv"]
        rows_lin = xv["lin"]
        airspeed = self.model.flight.airspeed
        tmp_lin = tmp[:2] if end_columns else tmp
        if len(rows_lin) == 3 and not end_columns:  # az = V j w alpha - V q + az_qdot j w q
            alpha, q, az = rows_lin
            np.multiply(q, -airspeed, out=az)
            np.multiply(alpha, self._ujw, out=tmp_lin)
            az += tmp_lin
            if accel:
                np.multiply(q, jw, out=tmp_lin)
                tmp_lin *= t.az_qdot
                az += tmp_lin
        if isinstance(t.alpha_q, np.ndarray) or t.alpha_q != 0:  # vane: alpha + alpha_q q
            np.multiply(rows_lin[1], t.alpha_q, out=tmp_lin)
            rows_lin[0] += tmp_lin
        if end_columns:  # the response, on every output: Zd U E_alpha + Md U E_q
            h, e_alpha, e_q = xv["cols"]
            np.multiply(e_alpha, zu, out=h)
            np.multiply(e_q, mu, out=tmp)
            h += tmp
            if len(rows_lin) == 3:  # the end-state terms of alpha_dot and q_dot in az
                az_alpha, az_q = xv["az_ends"]
                az_alpha -= airspeed
                if accel:
                    az_q -= t.az_qdot

    def rational_sums(self, input_spectrum: np.ndarray, data: np.ndarray, end_columns: bool,
                      batch: int) -> RationalSums | None:
        """The Gram sums of the likelihood's hot path for a batch size, or None.

        Available for the plain two-state model whose effects are all folded
        (:meth:`_linear_effects`): its columns are then ratios of fixed
        frequency rows with per-walker polynomial factors (:class:`RationalSums`).
        ``None`` for every other model (per-call effects, other prepared
        classes) and an empty batch; the caller then uses :meth:`response_columns`.
        """
        if type(self) is not PreparedModel or batch == 0:
            return None
        if not self._hot_path_ready:
            self._set_up_hot_path()
        if self._runtime_effects:
            return None
        return RationalSums(self, input_spectrum, data, end_columns, batch)

    def _rational_polys(self) -> tuple[dict, list[dict], list[tuple[dict, dict]], list]:
        """The 2x2 system's determinant and numerators as polynomials (:class:`RationalSums`).

        Returns ``(det, h, e, rows)``: each polynomial maps ``(monomial,
        row)`` to a real factor, the monomial a sorted tuple of variables (0-5:
        Za, Zq, Zd, Ma, Mq, Md; 6 on: the folded effects' parameters), the row
        ``(p, effect rows)``: ``(j omega)^p`` times the product of those rows of
        ``rows`` (the folded effects' dZa and dMa). ``h[o]``: numerator of the
        response of output o (times the input); ``e[o]``: of its two end
        columns, as :meth:`response_columns` forms them.
        """
        one, s = (0, ()), (1, ())
        var = [{((i,), one): 1.0} for i in range(6)]
        za, zq, zd, ma_base, mq, md = var
        rows: list[np.ndarray] = []

        def row_of(f: np.ndarray) -> tuple[int, float]:
            """Index of ``f`` among ``rows`` and its real factor.

            Rows that are real multiples of one another (to rounding), as the
            vortex downwash's dZa and dMa, are one row.
            """
            for i, g in enumerate(rows):
                c = float(np.vdot(g, f).real / np.vdot(g, g).real)
                if np.max(np.abs(f - c * g)) <= 1e-14 * np.max(np.abs(f)):
                    return i, c
            rows.append(f)
            return len(rows) - 1, 1.0

        a11 = _p_add({((), s): 1.0}, za, -1.0)
        ma = dict(ma_base)
        linear = self._linear_effects()
        folded = [f for i in sorted(linear) for f in linear[i]]
        for j, (_, f_za, f_ma) in enumerate(folded):
            for f, sign, target in ((f_za, -1.0, "a11"), (f_ma, 1.0, "ma")):
                if np.any(f != 0):
                    i, c = row_of(f)
                    term = {((6 + j,), (0, (i,))): c}
                    if target == "a11":
                        a11 = _p_add(a11, term, sign)
                    else:
                        ma = _p_add(ma, term, sign)
        a22 = _p_add({((), s): 1.0}, mq, -1.0)
        a12 = _p_add({((), one): 1.0}, zq)
        det = _p_add(_p_mul(a11, a22), _p_mul(a12, ma), -1.0)
        v = self.model.flight.airspeed
        sv = {((), s): v}
        n1 = _p_add(_p_mul(sv, a22), ma, -v)  # V (j w a22 - ma)
        n2 = _p_add(_p_mul(sv, a12), a11, -v)  # V (j w a12 - a11)
        states = {"alpha": (a22, a12), "q": (ma, a11), "az": (n1, n2)}
        ends = {"alpha": (a22, a12), "q": (ma, a11), "az": (_p_add(n1, det, -v), n2)}
        outputs = self.model.outputs
        h = [_p_add(_p_mul(zd, states[o][0]), _p_mul(md, states[o][1])) for o in outputs]
        return det, h, [ends[o] for o in outputs], rows

    def end_phase(self, duration: float) -> np.ndarray:
        """``exp(-j omega T)`` at the grid for a record length ``T`` [s], cached per length.

        Zero for an infinite length (frequency-response data, no end terms).
        """
        key = float(duration)
        if key not in self._phase_cache:
            self._phase_cache[key] = (np.exp(-self.jw * key) if np.isfinite(key)
                                      else np.zeros_like(self.jw))
        return self._phase_cache[key]


def _is_zero(value) -> bool:
    """True for the scalar 0 defaults of :class:`Terms` (not for arrays)."""
    return isinstance(value, float | int | complex) and value == 0


def _is_one(value) -> bool:
    """True for the scalar 1 defaults of :class:`Terms` (not for arrays)."""
    return isinstance(value, float | int | complex) and value == 1


class RationalSums:
    """The likelihood's Gram sums per output, from the model's rational form.

    For the two-state model whose effects are all folded (:meth:`PreparedModel.
    rational_sums`), every column of :meth:`PreparedModel.response_columns` is
    ``N / det``: the determinant ``det`` and the numerators ``N`` are sums of
    fixed frequency rows (``(j omega)^p``, the effects' dZa and dMa, times the
    input or the data) with real factors that are polynomials in the
    parameters of each walker. The residual of output o is ``r = (U N_h -
    Z det) / det``. The sums the likelihood needs are then, with the real
    weight ``w = 1/|det|^2``,

    * ``rho = sum w |U N_h - Z det|^2`` (the residual numerator formed per
      walker and frequency: one matrix product),
    * ``g_c = Re(E_c^H r) = sum_k e_ck sum w Re(conj(phi_k) (U N_h - Z det))``,
    * ``G_cd = Re(E_c^H E_d) = sum_kl e_ck e_dl sum w Re(conj(phi_k) phi_l)``,

    ``phi_k`` the rows of the end numerators, ``e_ck`` their factors. So per
    call: one product for the factors, two for ``det`` and the residual
    numerators, the weight, and the frequency sums as products against fixed
    rows (the end columns themselves are never formed); then the sums of
    ``g`` and ``G`` over their nonzero terms. Complex rows are stored as real
    ``(re..., im...)`` rows, whose dot products are ``Re(conj(a) b)``. Work
    arrays are kept per instance (one batch size; not for concurrent use).

    Parameters
    ----------
    prepared : PreparedModel
        The model bound to its grid.
    input_spectrum : ndarray
        Complex ``(n_freq,)``, as passed to :meth:`PreparedModel.response_columns`.
    data : ndarray
        Complex ``(n_outputs, n_freq)``: the measured outputs (rotated as the
        input is, see :meth:`PreparedModel.response_columns`).
    end_columns : bool
        Whether the end terms are profiled (sums ``g``, ``G`` too).
    batch : int
        Walkers per call.
    """

    def __init__(self, prepared: PreparedModel, input_spectrum: np.ndarray, data: np.ndarray,
                 end_columns: bool, batch: int) -> None:
        det, h, e, rows = prepared._rational_polys()
        jw, nf = prepared.jw, prepared.omega.size
        n_out = len(h)
        self.end_columns = end_columns
        self.batch = batch

        def row(key):
            power, effs = key
            value = np.ones(nf, complex) if power == 0 else jw**power
            for k in effs:
                value = value * rows[k]
            return value

        def split(c):
            return np.concatenate([c.real, c.imag])

        def factors(poly, key, sign=1.0):
            return {mono: sign * c for (mono, k), c in poly.items() if k == key}

        # the factors' entries: a constant one, det, the residual numerator of each
        # output (the input's rows, then the data's), the end numerators (o, c, row)
        det_keys = sorted({k for _, k in det})
        entries = [{(): 1.0}, *(factors(det, k) for k in det_keys)]
        h_keys = [sorted({k for _, k in poly}) for poly in h]
        n_res = max(len(k) for k in h_keys) + len(det_keys)
        res_rows = np.zeros((n_out, n_res, 2 * nf))
        u = np.asarray(input_spectrum, complex)
        z = np.asarray(data, complex).reshape(n_out, nf)
        for o in range(n_out):
            block = [factors(h[o], k) for k in h_keys[o]]
            block += [factors(det, k, -1.0) for k in det_keys]
            entries += block + [{}] * (n_res - len(block))
            for i, k in enumerate(h_keys[o]):
                res_rows[o, i] = split(u * row(k))
            for i, k in enumerate(det_keys):
                res_rows[o, len(h_keys[o]) + i] = split(z[o] * row(k))
        nd = 1 + len(det_keys)
        e_off = nd + n_out * n_res
        if end_columns:
            e_keys = sorted({k for pair in e for poly in pair for _, k in poly})
            entries += [factors(poly, k) for pair in e for poly in pair for k in e_keys]
        # the monomials (features): 1, every variable, then the products by degree
        self._n_fold = prepared._coef_map.shape[0] - 7  # the folded effects' parameters
        n_var = 6 + self._n_fold
        monos = {m for entry in entries for m in entry}
        higher = sorted((m for m in monos if len(m) > 1), key=lambda m: (len(m), m))
        features = [(), *((i,) for i in range(n_var)), *higher]
        index = {m: i for i, m in enumerate(features)}
        self._products = []  # (factor rows, slice, buffer): one multiplication per degree
        for degree in sorted({len(m) for m in higher}):
            group = [m for m in higher if len(m) == degree]
            lo = index[group[0]]
            self._products.append((np.array([index[m[:-1]] for m in group]
                                            + [index[m[-1:]] for m in group]),
                                   slice(lo, lo + len(group)),
                                   np.empty((2, len(group), batch))))
        cmap = np.zeros((len(entries), len(features)))
        for i, entry in enumerate(entries):
            for mono, c in entry.items():
                cmap[i, index[mono]] += c
        self._cmap = cmap
        fold = prepared._fold_columns
        if fold is None or fold == slice(6, 6 + self._n_fold):  # theta[:, :n_var] in one go
            self._fold = None
            self._scale = np.concatenate([prepared._base_scale, np.ones(self._n_fold)])[:, None]
        else:
            self._fold = fold
            self._scale = np.asarray(prepared._base_scale, float)[:, None]
        self._feat = np.ones((len(features), batch))
        # the factors and (with end columns) the moments, in one array for the terms
        n_moments = 0
        if end_columns:
            ne = len(e_keys)
            n_moments = ne * (ne + 1) // 2 + ne * n_out
        self._src = np.empty((len(entries) + n_moments, batch))
        self._coef = self._src[:len(entries)]
        det_rows = np.stack([split(row(k)) for k in det_keys])
        self._det_rows = np.stack([det_rows[:, :nf], det_rows[:, nf:]])  # re, im
        self._det_coef = self._coef[1:nd].T
        self._res_rows = res_rows
        self._res_coef = self._coef[nd:e_off].reshape(n_out, n_res, batch).transpose(0, 2, 1)
        self._det = np.empty((2, batch, nf))
        self._w = np.empty((batch, 2 * nf))  # the weight, twice (re and im halves)
        self._res = np.empty((n_out, batch, 2 * nf))
        self._y = np.empty((n_out, batch, 2 * nf))
        self._nf = nf
        self._w_halves = self._w.reshape(batch, 2, nf)
        self._w_one = self._det[0][:, None, :]
        self._w_t = self._det[0].T
        if not end_columns:
            return
        # moments: sum w Re(conj(phi_k) phi_l) (pairs k <= l), then sum w Re(conj(phi_k) r_o)
        ne = len(e_keys)
        phi = np.stack([split(row(k)) for k in e_keys])  # (ne, 2 nf)
        self._e_rows = phi
        cplx = phi[:, :nf] + 1j * phi[:, nf:]
        pairs = [(a, b) for a in range(ne) for b in range(a, ne)]
        self._q_rows = np.stack([(np.conj(cplx[a]) * cplx[b]).real for a, b in pairs])
        self._q = self._src[len(entries):len(entries) + len(pairs)]
        self._r = self._src[len(entries) + len(pairs):]
        pair_at = {p: len(entries) + i for i, p in enumerate(pairs)}
        r_at = len(entries) + len(pairs)

        def e_at(o, c, k):
            return e_off + (2 * o + c) * ne + k

        def nonzero(o, c):
            return [k for k in range(ne) if np.any(cmap[e_at(o, c, k)] != 0)]

        # every g and G is a sum of terms src[a] src[b] src[c] (factors and moments;
        # src[0] = 1); their targets are the rows of m (output, quantity) with the
        # quantities rho, g0, g1, G00, G01, G11
        terms = []  # (a, b, c, target)
        for o in range(n_out):
            for c in (0, 1):
                for k in nonzero(o, c):
                    terms.append((e_at(o, c, k), r_at + k * n_out + o, 0, 6 * o + 1 + c))
            for t, (c, d) in enumerate(((0, 0), (0, 1), (1, 1))):
                for k in nonzero(o, c):
                    for kk in nonzero(o, d):
                        if c == d and kk < k:  # G00, G11: (k, kk) and (kk, k) once, twice
                            continue
                        terms.append((e_at(o, c, k), e_at(o, d, kk),
                                      pair_at[min(k, kk), max(k, kk)], 6 * o + 3 + t,
                                      2.0 if c == d and kk != k else 1.0))
        self._term_index = np.array([t[:3] for t in terms]).T.reshape(-1)
        self._term_sum = np.zeros((6 * n_out, len(terms)))
        self._term_sum[[t[3] for t in terms], np.arange(len(terms))] = [
            t[4] if len(t) > 4 else 1.0 for t in terms]
        self._terms = np.empty((3, len(terms), batch))
        self._terms_flat = self._terms.reshape(-1, batch)
        self._r_flat = self._r.reshape(-1, n_out * batch)
        self._y_flat_t = self._y.reshape(n_out * batch, 2 * nf).T

    def __call__(self, theta: np.ndarray, m: np.ndarray) -> None:
        """Fill ``m`` ``(n_outputs, 6, batch)``: rho, g0, g1, G00, G01, G11 per output.

        Without end columns only rho (``m[:, 0]``). ``theta`` is ``(batch,
        n_params)``, checked by the caller; ``m`` C-contiguous. Non-finite
        values propagate (the caller turns them into ``inf``).
        """
        feat = self._feat
        if self._fold is None:
            np.multiply(theta[:, :self._scale.shape[0]].T, self._scale,
                        out=feat[1:1 + self._scale.shape[0]])
        else:
            np.multiply(theta[:, :6].T, self._scale, out=feat[1:7])
            feat[7:7 + self._n_fold] = theta[:, self._fold].T
        for factors, rows, buf in self._products:
            np.take(feat, factors, axis=0, out=buf.reshape(-1, buf.shape[-1]), mode="clip")
            np.multiply(buf[0], buf[1], out=feat[rows])
        coef = self._coef
        np.matmul(self._cmap, feat, out=coef)
        det, w, res, y = self._det, self._w, self._res, self._y
        np.matmul(self._det_coef, self._det_rows, out=det)  # re, im
        np.matmul(self._res_coef, self._res_rows, out=res)
        np.square(det, out=det)
        np.add(det[0], det[1], out=det[0])
        np.divide(1.0, det[0], out=det[0])  # w, once per frequency
        np.copyto(self._w_halves, self._w_one)  # and twice
        np.multiply(res, w, out=y)
        if self.end_columns:  # the moments and the terms of g and G, into m
            np.matmul(self._q_rows, self._w_t, out=self._q)
            np.matmul(self._e_rows, self._y_flat_t, out=self._r_flat)
            terms = self._terms
            np.take(self._src, self._term_index, axis=0, out=self._terms_flat, mode="clip")
            terms[0] *= terms[1]
            terms[0] *= terms[2]
            np.matmul(self._term_sum, terms[0], out=m.reshape(self._term_sum.shape[0], -1))
        np.vecdot(y, res, out=m[:, 0])


def _p_add(a: dict, b: dict, scale: float = 1.0) -> dict:
    """``a + scale b`` of two polynomials (:meth:`PreparedModel._rational_polys`)."""
    out = dict(a)
    for key, c in b.items():
        out[key] = out.get(key, 0.0) + scale * c
    return {k: c for k, c in out.items() if c != 0.0}


def _p_mul(a: dict, b: dict) -> dict:
    """Product of two polynomials (:meth:`PreparedModel._rational_polys`)."""
    out: dict = {}
    for (ma, (pa, ea)), ca in a.items():
        for (mb, (pb, eb)), cb in b.items():
            key = (tuple(sorted(ma + mb)), (pa + pb, tuple(sorted(ea + eb))))
            out[key] = out.get(key, 0.0) + ca * cb
    return {k: c for k, c in out.items() if c != 0.0}
