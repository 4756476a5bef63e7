"""The compiled part of ltvid (PyO3). Use the functions of ``ltvid`` itself: they check and
convert their arguments and name the keys; these take them positionally, resolved."""

from typing import Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

class LtvidError(ValueError): ...

class Fitted:
    @property
    def warnings(self) -> list[Tuple[str, str]]: ...
    @property
    def ts(self) -> float: ...
    @property
    def samples(self) -> int: ...
    def names(self) -> list[str]: ...
    def is_varying(self, name: str) -> bool: ...
    def series(self, name: str) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def at(self, name: str, t: float) -> Tuple[float, float]: ...
    def poles(
        self, times: npt.NDArray[np.float64]
    ) -> Tuple[npt.NDArray[np.complex128], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def frozen_response(
        self, times: npt.NDArray[np.float64], f_hz: npt.NDArray[np.float64], sign: float = 1.0
    ) -> Tuple[npt.NDArray[np.complex128], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def diagnostics(self) -> dict: ...

class _Options(TypedDict):
    """The resolved options (``ltvid._options``): the TOML keys, "auto" as None, the
    controller as JSON."""

    band_hz: Tuple[float, float]
    na: int
    nb: int
    varying: Sequence[str]
    fixed: Optional[str]
    length_scale_s: Optional[float]
    prior_std: Optional[float]
    method: str
    input_intersample: str
    iwls_iterations: int
    transient_terms: Optional[int]
    smooth_term: bool
    controller: Optional[str]
    weighting: str
    noise_check: str
    tones_hz: Sequence[float]

def fit(
    u: npt.NDArray[np.float64], y: npt.NDArray[np.float64], ts: float, options: _Options
) -> Fitted: ...
def fit_many(
    records: Sequence[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], float]],
    options: _Options,
) -> list[Union[Fitted, LtvidError]]: ...
def multisine(
    period_s: float,
    band_hz: Tuple[float, float],
    rms: float,
    samples: int,
    sample_rate_hz: float,
    lines: Optional[int],
    selection: str,
    phases: str,
    seed: int,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def detrend(
    x: npt.NDArray[np.float64],
    ts: float,
    terms: Optional[int],
    max_terms: int,
    lowest_excited_hz: Optional[float],
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]: ...
def run(path: str, out: Optional[str] = None) -> Tuple[str, str]: ...
def run_record(
    u: npt.NDArray[np.float64],
    y: npt.NDArray[np.float64],
    ts: float,
    experiment_json: str,
    reference: Optional[npt.NDArray[np.float64]] = None,
    scheduling: Optional[npt.NDArray[np.float64]] = None,
    scheduling_second: Optional[npt.NDArray[np.float64]] = None,
) -> str: ...
