"""ltvid from Python: identify a nonlinear SISO system as a linear time-varying (LTV) model
along a slowly varying setpoint,

    sum_n a_n(t) y~^(n)(t) = sum_m b_m(t) u~^(m)(t) + f~(t),

by the same Rust code as the ``ltvid`` command line (no second implementation). The method
and every option are documented in the repository's ``docs/method.md`` and
``docs/experiment.md``; the options here carry the names of the experiment file's keys.

Arrays are ``float64`` NumPy arrays; :func:`fit` and :func:`fit_many` work on a private
read-only copy of the signals (the estimate keeps it, so changing yours later changes
nothing), and the arrays they return are read-only; the work releases the GIL; every error
of the Rust code is a :class:`LtvidError` (a ``ValueError``).
"""

from __future__ import annotations

import errno
import inspect
import json
import os
import warnings as _warnings
from typing import Any, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _ltvid
from ._ltvid import LtvidError

__all__ = [
    "Estimate",
    "LtvidError",
    "LtvidWarning",
    "detrend",
    "fit",
    "fit_many",
    "multisine",
    "run",
    "run_record",
]
__version__ = _ltvid.__version__


class LtvidWarning(UserWarning):
    """A doubtful result of ltvid (its ``code`` is the first word of the message, as in
    ``docs/experiment.md``, "Warnings"): ``warnings.simplefilter("error", LtvidWarning)``
    makes every one an error, as ``ltvid run --strict`` does."""


def _signal(name: str, x: Any) -> np.ndarray:
    """``x`` as a contiguous 1-D float64 array (the same object when it already is one)."""
    if isinstance(x, np.ndarray) and x.dtype.kind == "c":
        raise LtvidError(f"{name} is complex ({x.dtype}): ltvid takes real signals")
    try:
        array = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise LtvidError(f"{name} is not an array of numbers: {error}") from None
    if array.ndim != 1:
        raise LtvidError(f"{name} must be one-dimensional, got shape {array.shape}")
    return array


def _own(x: np.ndarray) -> np.ndarray:
    """A private read-only copy of ``x``: what the fit reads and the :class:`Estimate`
    keeps, so that the caller changing its array later (or from another thread while the
    GIL is released) changes neither the fit nor a refit from the pickled record."""
    copy = np.array(x, dtype=np.float64, copy=True)
    copy.flags.writeable = False
    return copy


def _real(name: str, value: Any, *, positive: bool = False) -> float:
    """``value`` as a float when it is one real number (a Python or NumPy scalar, not a
    bool, an array or a string), else an :class:`LtvidError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        shape = getattr(value, "shape", None)
        kind = f"an array of shape {shape}" if shape is not None else type(value).__name__
        raise LtvidError(f"{name} must be a real number, got {kind} ({value!r:.60})")
    number = float(value)
    if not np.isfinite(number) or (positive and number <= 0.0):
        what = "a positive finite number" if positive else "a finite number"
        raise LtvidError(f"{name} must be {what}, got {number!r}")
    return number


def _whole(name: str, value: Any, *, minimum: int = 0) -> int:
    """``value`` as an int when it is a whole number (an int or NumPy integer, not a bool
    or a float such as 2.7), at least ``minimum``; else an :class:`LtvidError` naming it."""
    if name in ("na", "nb") and isinstance(value, (list, tuple)):
        raise LtvidError(
            f'{name} = {value!r:.60} is a structure search, which fit does not run: use '
            f'run_record(u, y, ts, {{"model": {{"{name}": {list(value)!r:.40}, ...}}, ...}}), '
            "whose summary's structure_search ranks the candidates"
        )
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise LtvidError(
            f"{name} must be a whole number (an int), got {type(value).__name__} {value!r:.60}"
        )
    if int(value) < minimum:
        raise LtvidError(f"{name} must be at least {minimum}, got {int(value)}")
    return int(value)


def _text(name: str, value: Any, allowed: Optional[Sequence[str]] = None) -> str:
    """``value`` when it is a string (one of ``allowed`` when given), else an
    :class:`LtvidError` naming ``name``."""
    if not isinstance(value, str):
        raise LtvidError(f"{name} must be a string, got {type(value).__name__} {value!r:.60}")
    if allowed is not None and value not in allowed:
        raise LtvidError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value


def _options(
    band_hz: Sequence[float],
    na: int,
    nb: int,
    varying: Iterable[str],
    fixed: Optional[str],
    length_scale_s: Union[float, str],
    prior_std: Union[float, str],
    method: str,
    input_intersample: str,
    iwls_iterations: int,
    transient_terms: Optional[int],
    smooth_term: bool,
    controller: Optional[Mapping[str, Any]] = None,
    weighting: str = "auto",
    noise_check: str = "out_of_band",
    tones_hz: Sequence[float] = (),
) -> dict:
    if isinstance(band_hz, (str, bytes)) or not hasattr(band_hz, "__len__") or len(band_hz) != 2:
        raise LtvidError(f"band_hz must be two numbers (f_min, f_max) in Hz, got {band_hz!r:.60}")
    band = (_real("band_hz[0]", band_hz[0], positive=True), _real("band_hz[1]", band_hz[1], positive=True))
    if varying == "search":
        raise LtvidError(
            'varying = "search" is a structure search, which fit does not run: use run_record with {"model": {"varying": "search"}, ...}'
        )
    if varying == "all":
        # Every coefficient but the fixed one (default b0 for nb = 0, else a<na>), as the
        # experiment key means.
        orders = (_whole("na", na), _whole("nb", nb))
        default = "b0" if orders[1] == 0 else f"a{orders[0]}"
        names = [f"a{k}" for k in range(orders[0] + 1)] + [f"b{k}" for k in range(orders[1] + 1)]
        varying = [n for n in names if n != (default if fixed is None else fixed)]
    if isinstance(varying, str):
        varying = (varying,)
    try:
        varying = [_text("varying's entries", v) for v in varying]
    except TypeError:
        raise LtvidError(
            f'varying must be coefficient names ("a0", ...), got {varying!r:.60}'
        ) from None

    def hyper(key: str, value: Union[float, str]) -> Optional[float]:
        if value == "auto" or value is None:
            return None
        if isinstance(value, str):
            raise LtvidError(f'{key} must be a positive number or "auto", got {value!r}')
        return _real(key, value, positive=True)

    if not isinstance(smooth_term, (bool, np.bool_)):
        raise LtvidError(f"smooth_term must be True or False, got {smooth_term!r:.60}")
    if isinstance(tones_hz, (str, bytes)) or not hasattr(tones_hz, "__iter__"):
        raise LtvidError(f"tones_hz must be frequencies in Hz, got {tones_hz!r:.60}")
    tones = [_real("tones_hz's entries", f, positive=True) for f in tones_hz]
    if any(not band[0] < f < band[1] for f in tones):
        raise LtvidError(f"tones_hz {tones} must lie inside the band {band} Hz")
    if controller is not None and not isinstance(controller, Mapping):
        raise LtvidError(f"controller must be a dict (a [data] controller table), got {type(controller).__name__}")
    return dict(
        band_hz=band,
        na=_whole("na", na),
        nb=_whole("nb", nb),
        varying=varying,
        fixed=None if fixed is None else _text("fixed", fixed),
        length_scale_s=hyper("length_scale_s", length_scale_s),
        prior_std=hyper("prior_std", prior_std),
        method=_text("method", method, ("gtls", "ls")),
        weighting=_text("weighting", weighting, ("auto", "residual", "output_error")),
        noise_check=_text("noise_check", noise_check, ("out_of_band", "given_input", "off")),
        input_intersample=_text("input_intersample", input_intersample, ("band_limited", "zoh")),
        iwls_iterations=_whole("iwls_iterations", iwls_iterations),
        transient_terms=None if transient_terms is None else _whole("transient_terms", transient_terms),
        smooth_term=bool(smooth_term),
        controller=None if controller is None else json.dumps(dict(controller)),
        tones_hz=tones,
    )


class Estimate:
    """A fitted LTV model.

    Attributes:
        t: sample times of the record, s.
        coefficients: name -> the coefficient at every sample (``a0`` .. ``b<nb>``).
        std: name -> its posterior std at every sample.
        constants: name -> ``(value, std)`` of the coefficients that do not vary.
        diagnostics: what the fit reports (IWLS passes, condition number, evidence, ...).
        warnings: ``(code, message)`` of what the fit's checks found (the residual tests,
            convergence, conditioning, the length scale); :func:`fit` also issues each as
            an :class:`LtvidWarning`.
        options: the options it was fitted with.

    ``coefficients`` and ``std`` are evaluated at every sample on first use. ``poles`` and
    ``frozen_response`` ask the Rust model. A pickled estimate carries its arrays and its
    record; unpickled, those two methods fit the record again first (deterministic: the
    same numbers).
    """

    def __init__(self, fitted: Any, record: Tuple, options: dict) -> None:
        self._fitted = fitted
        self._record = record
        self.options = options
        self.t = np.arange(fitted.samples) * fitted.ts
        self.constants = {
            name: fitted.at(name, 0.0) for name in fitted.names() if not fitted.is_varying(name)
        }
        self.diagnostics = fitted.diagnostics()
        #: What the fit's checks found: ``(code, message)`` pairs.
        self.warnings = list(fitted.warnings)
        self._series: Optional[Tuple[dict, dict]] = None

    def __repr__(self) -> str:
        names = ", ".join(self.options["varying"])
        constants = ", ".join(
            f"{name}={value:.6g}±{std:.2g}" for name, (value, std) in self.constants.items()
        )
        return (
            f"Estimate(na={self.options['na']}, nb={self.options['nb']}, varying=({names}), "
            f"samples={len(self.t)}, constants=({constants}))"
        )

    def _evaluated(self) -> Tuple[dict, dict]:
        if self._series is None:
            model = self._model()
            values, stds = {}, {}
            for name in model.names():
                values[name], stds[name] = model.series(name)
                values[name].flags.writeable = False
                stds[name].flags.writeable = False
            self._series = (values, stds)
        return self._series

    @property
    def coefficients(self) -> dict:
        return self._evaluated()[0]

    @property
    def std(self) -> dict:
        return self._evaluated()[1]

    def _model(self) -> Any:
        if self._fitted is None:
            u, y, ts = self._record
            self._fitted = _ltvid.fit(u, y, ts, self.options)
        return self._fitted

    def _times(self, t: Any) -> np.ndarray:
        """``t`` as times of the record: an :class:`LtvidError` for a time outside
        ``[0, duration]`` (a time-varying model says nothing there)."""
        times = _signal("t", np.atleast_1d(t))
        duration = len(self.t) * self._record[2]
        outside = (times < 0.0) | (times > duration) | ~np.isfinite(times)
        if outside.any():
            bad = times[outside][0]
            raise LtvidError(
                f"t = {bad!r} is outside the record [0, {duration!r}] s: the model is known on the record only"
            )
        return times

    def poles(self, t: Union[float, Sequence[float]]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frozen poles at times ``t``.

        Parameters
        ----------
        t : float or sequence of float
            Times inside the record, s.

        Returns
        -------
        (poles, std_re, std_im) : tuple of ndarray
            Each ``[time, branch]`` (time first, as :meth:`frozen_response`), read-only.
        """
        out = []
        for part in self._model().poles(self._times(t)):
            # The Rust model gives [branch, time].
            array = np.ascontiguousarray(np.asarray(part).T)
            array.flags.writeable = False
            out.append(array)
        return tuple(out)

    def frozen_response(
        self, t: Union[float, Sequence[float]], f_hz: Union[float, Sequence[float]], sign: float = 1.0
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The frozen response ``sign B(t, j w) / A(t, j w)``.

        Parameters
        ----------
        t : float or sequence of float
            Times inside the record, s.
        f_hz : float or sequence of float
            Frequencies, Hz.
        sign : float
            ``1`` or ``-1`` (a cell's impedance, its current positive on discharge).

        Returns
        -------
        (values, std_re, std_im) : tuple of ndarray
            Each ``[time, frequency]``.
        """
        return self._model().frozen_response(
            self._times(t), _signal("f_hz", np.atleast_1d(f_hz)), _real("sign", sign)
        )

    def to_pandas(self):
        """The coefficients and their std as a ``pandas.DataFrame`` indexed by ``t``."""
        import pandas as pd

        columns = dict(self.coefficients)
        columns.update({f"{name}_std": s for name, s in self.std.items()})
        return pd.DataFrame(columns, index=pd.Index(self.t, name="t"))

    def __getstate__(self) -> dict:
        self._evaluated()
        state = dict(self.__dict__)
        state["_fitted"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


def fit(
    u: Any,
    y: Any,
    ts: float,
    *,
    band_hz: Sequence[float],
    na: int = 2,
    nb: int = 0,
    varying: Iterable[str] = ("a0",),
    fixed: Optional[str] = None,
    length_scale_s: Union[float, str] = "auto",
    prior_std: Union[float, str] = "auto",
    method: str = "gtls",
    input_intersample: str = "band_limited",
    iwls_iterations: int = 10,
    transient_terms: Optional[int] = None,
    smooth_term: bool = True,
    controller: Optional[Mapping[str, Any]] = None,
    weighting: str = "auto",
    noise_check: str = "out_of_band",
    tones_hz: Sequence[float] = (),
) -> Estimate:
    """Fit the LTV model to the small-signal input ``u`` and output ``y`` sampled every
    ``ts`` seconds (detrend them first, :func:`detrend`), on the band ``band_hz``.

    The keyword options are the ``[model]`` and ``[estimator]`` keys of an experiment file
    (``ltvid keys model``, ``ltvid keys estimator``).

    Parameters
    ----------
    u, y : array_like of float, 1-D, equal length
        The input and output (a private read-only copy is kept).
    ts : float
        The sample time, s (positive).
    band_hz : (float, float)
        The band ``(f_min, f_max)`` the model is fitted on, Hz.
    na, nb : int
        The output and input orders.
    varying : str or sequence of str
        The coefficients that vary in time (``"a0"``, ...), or ``"all"``: every one but the
        fixed one.
    fixed : str, optional
        The coefficient fixed to 1 (default ``b0`` for ``nb = 0``, else ``a<na>``).
    length_scale_s, prior_std : float or "auto"
        The prior's length scale (s) and std; ``"auto"``: by evidence.
    method : {"gtls", "ls"}
        Errors in variables, or least squares with IWLS only.
    input_intersample : {"band_limited", "zoh"}
        How the input behaves between samples.
    iwls_iterations : int
        The most reweighted solves after the first.
    transient_terms : int, optional
        Terms of the transient polynomial (default ``max(na, nb) + 2``).
    smooth_term : bool
        Include the smooth term ``f(t)``.
    controller : dict, optional
        In closed loop ``u = C (r - y)``, the known controller through which the output's
        noise is fed back, e.g. ``{"kind": "continuous_pid", "p": 300, "i": 20, "d": 10,
        "derivative_filter_hz": None}`` or ``{"kind": "digital_pid", "p": ..., "i": ...,
        "d": ..., "derivative_filter_hz": 20.0, "delay_samples": 1}`` (the ``[data]
        controller`` tables; ``"continuous"`` / ``"digital"`` and ``kp``, ``ki``, ``kd``
        are the same, as in every controller of an experiment file); open loop without it.
    weighting : {"auto", "residual", "output_error"}
        How the bins are weighted.
    noise_check : {"out_of_band", "given_input", "off"}
        How the errors-in-variables noise level is checked against the output's floor
        above the band.
    tones_hz : sequence of float
        Narrowband output the input does not explain (an OCV ripple swept through in
        time), fitted beside the model as tones whose amplitude drifts slowly; each inside
        the band (docs/method.md, "Tones between the lines"). An experiment file's
        ``tones_hz = "auto"`` finds them; here they are given.

    Returns
    -------
    Estimate
        The fitted model; its ``warnings`` are also issued as :class:`LtvidWarning`.

    Raises
    ------
    LtvidError
        An argument of the wrong kind (named), bad data (NaN, unequal lengths, a band the
        record cannot hold), an input without power in the band, a singular problem.
    """
    u, y = _signal("u", u), _signal("y", y)
    options = _options(
        band_hz, na, nb, varying, fixed, length_scale_s, prior_std, method,
        input_intersample, iwls_iterations, transient_terms, smooth_term, controller,
        weighting, noise_check, tones_hz,
    )
    ts = _real("ts", ts, positive=True)
    u, y = _own(u), _own(y)
    fitted = _ltvid.fit(u, y, ts, options)
    estimate = Estimate(fitted, (u, y, ts), options)
    for code, message in estimate.warnings:
        _warnings.warn(f"{code}: {message}", LtvidWarning, stacklevel=2)
    return estimate


def fit_many(
    records: Iterable[Tuple[Any, Any, float]], *, errors: str = "return", **options: Any
) -> list:
    """Fit many records ``(u, y, ts)`` with the same options (those of :func:`fit`) in
    parallel on this machine's cores.

    Parameters
    ----------
    records : iterable of (u, y, ts)
        The records; each is checked alone (a record that is not one, or whose arrays are
        not 1-D numbers, is that record's error, not the batch's).
    errors : {"return", "raise"}
        ``"return"`` (default): the list holds an :class:`LtvidError` where a record
        failed, and one failure never fails the others (``isinstance(r, ltvid.Estimate)``
        tells them apart). ``"raise"``: the first failure is raised after all were tried,
        naming its record.
    **options
        Those of :func:`fit`.

    Returns
    -------
    list
        One :class:`Estimate` (or, with ``errors="return"``, one :class:`LtvidError`) per
        record, in order.
    """
    _text("errors", errors, ("return", "raise"))
    checked: list = []
    for k, record in enumerate(records):
        try:
            u, y, ts = record
            checked.append(
                (
                    _own(_signal(f"records[{k}] u", u)),
                    _own(_signal(f"records[{k}] y", y)),
                    _real(f"records[{k}] ts", ts, positive=True),
                )
            )
        except LtvidError as error:
            checked.append(error)
        except (TypeError, ValueError):
            checked.append(LtvidError(f"records[{k}] must be (u, y, ts), got {type(record).__name__}"))
    band_hz = options.pop("band_hz", None)
    # fit's keyword defaults, the one place they are written.
    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(fit).parameters.items()
        if parameter.kind is inspect.Parameter.KEYWORD_ONLY and name != "band_hz"
    }
    unknown = set(options) - set(defaults)
    if unknown:
        raise LtvidError(f"unknown options {sorted(unknown)}: fit_many takes those of fit")
    defaults.update(options)
    resolved = _options(band_hz, **defaults)
    good = [r for r in checked if not isinstance(r, LtvidError)]
    fitted = iter(_ltvid.fit_many(good, resolved))
    results = []
    for record in checked:
        if isinstance(record, LtvidError):
            results.append(record)
            continue
        r = next(fitted)
        results.append(r if isinstance(r, LtvidError) else Estimate(r, record, resolved))
    if errors == "raise":
        for k, r in enumerate(results):
            if isinstance(r, LtvidError):
                raise LtvidError(f"record {k}: {r}") from r
    return results


def multisine(
    period_s: float,
    band_hz: Sequence[float],
    rms: float,
    *,
    samples: int,
    sample_rate_hz: float,
    lines: Optional[int] = None,
    selection: str = "random",
    phases: str = "optimised",
    seed: int = 1,
) -> Tuple[np.ndarray, np.ndarray]:
    """A periodic multisine of low crest factor (the ``[simulate.multisine]`` keys).

    Parameters
    ----------
    period_s : float
        The period, s.
    band_hz : (float, float)
        The excited band ``(f_min, f_max)``, Hz.
    rms : float
        The RMS of the signal.
    samples : int
        Samples returned.
    sample_rate_hz : float
        Their rate, Hz.
    lines : int, optional
        How many lines of the band ``selection = "random"`` excites.
    selection : {"random", "all", "odd", "random_odd"}
        Which harmonics of ``1 / period_s`` in the band carry power.
    phases : {"optimised", "schroeder", "random"}
        The phases (``"optimised"``: crest-factor descent).
    seed : int
        The random selection's and phases' seed.

    Returns
    -------
    (t, u) : tuple of ndarray
        The times, s, and the multisine at them.
    """
    return _ltvid.multisine(
        float(period_s), (float(band_hz[0]), float(band_hz[1])), float(rms), int(samples),
        float(sample_rate_hz), lines, selection, phases, int(seed),
    )


def detrend(
    x: Any,
    ts: float,
    *,
    terms: Union[int, str] = "auto",
    max_terms: int = 10,
    lowest_excited_hz: Optional[float] = None,
) -> Tuple[np.ndarray, np.ndarray, int]:
    """Remove a linear trend plus ``K`` (co)sines of the record from ``x`` (the
    ``[detrend]`` keys, ``method = "harmonics"``).

    Parameters
    ----------
    x : array_like of float, 1-D
        The signal.
    ts : float
        Its sample time, s.
    terms : int or "auto"
        ``K``, or ``"auto"``: by BIC up to ``max_terms``.
    max_terms : int
        The largest ``K`` tried with ``"auto"``.
    lowest_excited_hz : float, optional
        The excitation's lowest frequency: the trend stays below it.

    Returns
    -------
    (detrended, trend, K) : tuple
        ``x`` less its trend, the trend, and the ``K`` used.
    """
    k = None if terms == "auto" else int(terms)
    ts = _real("ts", ts, positive=True)
    return _ltvid.detrend(_signal("x", x), ts, k, _whole("max_terms", max_terms), lowest_excited_hz)


def run(path: str, out: Optional[str] = None) -> Tuple[Mapping[str, Any], str]:
    """Run an experiment file as ``ltvid run`` does, writing its outputs.

    Parameters
    ----------
    path : str or path-like
        The experiment file (``docs/experiment.md``).
    out : str or path-like, optional
        The output directory (default: the file's ``[output] dir``).

    Returns
    -------
    (summary, directory) : tuple
        ``summary.json`` as a dict, and the directory written.

    Raises
    ------
    LtvidError
        A bad experiment or record (named), a directory that holds files ltvid did not
        write; ``FileNotFoundError`` for a missing file.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(errno.ENOENT, "no experiment file", str(path))
    text, directory = _ltvid.run(str(path), None if out is None else str(out))
    return json.loads(text), directory


def _without_none(value: Any) -> Any:
    """``value`` with the ``None`` entries of its dicts dropped (TOML has no null: a key
    left out takes its default)."""
    if isinstance(value, Mapping):
        return {str(k): _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_without_none(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def run_record(
    u: Any,
    y: Any,
    ts: float,
    experiment: Mapping[str, Any],
    *,
    reference: Any = None,
    scheduling: Any = None,
) -> Mapping[str, Any]:
    """Run a whole experiment on a record in memory, as ``ltvid run`` on a CSV, writing
    nothing: detrending, the structure search, estimation, the fits and residual tests,
    the LPV fits, the baselines and the warnings, as ``summary.json``'s dict (its
    ``warnings``: a list of ``{code, message}``).

    ``experiment`` holds the experiment file's tables as dicts (``docs/experiment.md``):
    ``{"name": ..., "model": {...}, "estimator": {...}, "detrend": {...}, ...}``; its
    ``data`` table is filled in (``u``, ``y``, and ``reference`` / ``scheduling`` when
    given here) and may add ``controller`` and ``period_s``. ``u`` and ``y`` are the
    record as measured (the experiment's ``[detrend]`` applies).

    Parameters
    ----------
    u, y : array_like of float, 1-D, equal length
        The record's input and output.
    ts : float
        The sample time, s.
    experiment : dict
        The experiment file's tables (lists for a structure search: ``{"model": {"na":
        [1, 2]}}``).
    reference : array_like of float, optional
        The loop's reference (``[data] reference``).
    scheduling : array_like of float, or a pair of them, optional
        The scheduling column (``[data] scheduling``), or two, ``(soc, temp_c)``: the
        LPV maps of both (``docs/method.md``, "A second scheduling variable").

    Returns
    -------
    dict
        ``summary.json``'s content.

    Raises
    ------
    LtvidError
        An unknown key (by its path in ``experiment``), bad data, a failed estimation.
    """
    u, y = _signal("u", u), _signal("y", y)
    tables = dict(experiment)
    data = dict(tables.get("data", {}))
    data.update(csv="(in memory)", time="t", input="u", output="y")
    if reference is not None:
        reference = _signal("reference", reference)
        data["reference"] = "r"
    second = None
    if isinstance(scheduling, (tuple, list)) and len(scheduling) == 2:
        scheduling, second = _signal("scheduling", scheduling[0]), _signal("scheduling", scheduling[1])
        data["scheduling"] = ["p", "q"]
    elif scheduling is not None:
        scheduling = _signal("scheduling", scheduling)
        data["scheduling"] = "p"
    tables["data"] = data
    tables.setdefault("name", "record")
    text = _ltvid.run_record(
        u,
        y,
        _real("ts", ts, positive=True),
        json.dumps(_without_none(tables)),
        reference,
        scheduling,
        second,
    )
    return json.loads(text)
