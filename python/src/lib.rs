//! Python bindings of ltvid (`import ltvid`; the pure-Python layer is `ltvid/__init__.py`).
//!
//! Every function calls the same Rust code as the `ltvid` binary and the crates: no second
//! implementation. Arrays come in as `float64` NumPy arrays (read in place when contiguous:
//! the Python layer converts and checks dtype and shape first) and go out as new NumPy
//! arrays that own the Rust vectors (no copy). The GIL is released while Rust works, and
//! every Rust error becomes `ltvid.LtvidError` (a `ValueError`) with the same message.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use ltvid::analysis::{frozen_poles, frozen_response};
use ltvid::estimator::{Coefficient, LtvEstimate, LtvEstimator};
use ltvid::signals::{MultisineSpec, TrendTerms};

mod key_path;
mod options;

use options::{Options, parse_enum};

create_exception!(
    ltvid,
    LtvidError,
    PyValueError,
    "An error of ltvid's Rust code (bad input, an unidentifiable model, a failed run), with its message."
);

/// A float64 vector out.
type Vector<'py> = Bound<'py, PyArray1<f64>>;
/// Two float64 vectors out.
type Vectors<'py> = (Vector<'py>, Vector<'py>);
/// A complex table with the std of its real and imaginary parts, `[row, column]` each.
type ComplexTable<'py> = (
    Bound<'py, PyArray2<numpy::Complex64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// A Rust error as `LtvidError`.
fn err(e: impl std::fmt::Display) -> PyErr {
    LtvidError::new_err(e.to_string())
}

/// The coefficient `name` stands for (`"a0"`, `"b1"`), or `LtvidError` naming it.
fn coefficient(name: &str) -> PyResult<Coefficient> {
    Coefficient::try_from(name).map_err(err)
}

/// A fitted LTV model (wrapped by `ltvid.Estimate` on the Python side).
#[pyclass(module = "ltvid._ltvid", frozen)]
struct Fitted {
    estimate: LtvEstimate,
    /// What the fit's checks found, `(code, message)` (`ltvid::pipeline::checks::fit`).
    warnings: Vec<(String, String)>,
}

/// A fit of `options` to one record with its checks: refused when the input has no power
/// in the band, else the estimate and its warnings.
fn checked_fit(
    estimator: &LtvEstimator,
    options: &Options,
    (u, y, ts): (&[f64], &[f64], f64),
) -> Result<Fitted, String> {
    let band = [options.band_hz.0, options.band_hz.1];
    if let Some(why) = ltvid::pipeline::checks::fit::unexciting_input(u, ts, band) {
        return Err(why);
    }
    let estimate = estimator.fit(u, y, ts).map_err(|e| e.to_string())?;
    let warnings = ltvid::pipeline::checks::fit::on_fit(&estimate, u, options.iwls_iterations > 0)
        .into_iter()
        .map(|w| (w.code.as_str().to_string(), w.message))
        .collect();
    Ok(Fitted { estimate, warnings })
}

#[pymethods]
impl Fitted {
    /// What the fit's checks found: `(code, message)` pairs (the codes of
    /// `docs/experiment.md`, "Warnings").
    #[getter]
    fn warnings(&self) -> Vec<(String, String)> {
        self.warnings.clone()
    }

    /// Sample time, s.
    #[getter]
    fn ts(&self) -> f64 {
        self.estimate.sample_time_s()
    }

    /// Number of samples of the record.
    #[getter]
    fn samples(&self) -> usize {
        self.estimate.samples()
    }

    /// Names of all coefficients `a0..a_na, b0..b_nb`.
    fn names(&self) -> Vec<String> {
        self.estimate
            .coefficients()
            .iter()
            .map(|c| c.to_string())
            .collect()
    }

    /// Whether `name` varies in time.
    fn is_varying(&self, name: &str) -> PyResult<bool> {
        self.estimate.is_varying(coefficient(name)?).map_err(err)
    }

    /// `(values, stds)` of coefficient `name` at every sample.
    fn series<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Vectors<'py>> {
        let c = coefficient(name)?;
        let (values, stds) = py
            .detach(|| self.estimate.coefficient_series(c))
            .map_err(err)?;
        Ok((values.into_pyarray(py), stds.into_pyarray(py)))
    }

    /// `(value, std)` of coefficient `name` at time `t`.
    fn at(&self, name: &str, t: f64) -> PyResult<(f64, f64)> {
        Ok((
            self.estimate
                .coefficient(coefficient(name)?, t)
                .map_err(err)?,
            self.estimate
                .coefficient_std(coefficient(name)?, t)
                .map_err(err)?,
        ))
    }

    /// Frozen poles at `times`: `(poles, std_re, std_im)`, each `[branch, time]`.
    fn poles<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<ComplexTable<'py>> {
        let times = times.as_slice()?.to_vec();
        let tracks = py
            .detach(|| frozen_poles(&self.estimate, &times))
            .map_err(err)?;
        let to2 = |rows: Vec<Vec<f64>>| PyArray2::from_vec2(py, &rows).map_err(err);
        let poles: Vec<Vec<numpy::Complex64>> = tracks
            .branches
            .iter()
            .map(|b| {
                b.iter()
                    .map(|p| numpy::Complex64::new(p.re, p.im))
                    .collect()
            })
            .collect();
        Ok((
            PyArray2::from_vec2(py, &poles).map_err(err)?,
            to2(tracks.std_re)?,
            to2(tracks.std_im)?,
        ))
    }

    /// The frozen response `sign B(t, jw) / A(t, jw)` at every pair of `times` and
    /// `f_hz` (time-major): `(values, std_re, std_im)`, each `[time, frequency]`.
    #[pyo3(signature = (times, f_hz, sign = 1.0))]
    fn frozen_response<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
        f_hz: PyReadonlyArray1<'py, f64>,
        sign: f64,
    ) -> PyResult<ComplexTable<'py>> {
        let (times, f_hz) = (times.as_slice()?.to_vec(), f_hz.as_slice()?.to_vec());
        let values = py
            .detach(|| frozen_response(&self.estimate, &times, &f_hz, sign))
            .map_err(err)?;
        let rows = |pick: &dyn Fn(&ltvid::analysis::FrozenValue) -> f64| -> Vec<Vec<f64>> {
            values
                .chunks(f_hz.len())
                .map(|r| r.iter().map(pick).collect())
                .collect()
        };
        let complex: Vec<Vec<numpy::Complex64>> = values
            .chunks(f_hz.len())
            .map(|r| {
                r.iter()
                    .map(|v| numpy::Complex64::new(v.value.re, v.value.im))
                    .collect()
            })
            .collect();
        Ok((
            PyArray2::from_vec2(py, &complex).map_err(err)?,
            PyArray2::from_vec2(py, &rows(&|v| v.std_re)).map_err(err)?,
            PyArray2::from_vec2(py, &rows(&|v| v.std_im)).map_err(err)?,
        ))
    }

    /// What the fit reports, as a dict.
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = &self.estimate.diagnostics;
        let out = PyDict::new(py);
        out.set_item("iwls_iterations", d.iwls_iterations)?;
        out.set_item("converged", d.converged)?;
        out.set_item("cost", d.cost)?;
        out.set_item("condition_number", d.condition_number)?;
        out.set_item("log_evidence", d.log_evidence)?;
        out.set_item("length_scale_s", d.length_scale_s)?;
        out.set_item("prior_std", d.prior_std.clone())?;
        out.set_item("basis_count", d.basis_count)?;
        out.set_item("bins", d.bins.len())?;
        out.set_item("unknowns", d.unknowns)?;
        out.set_item("sensor_noise_variance", d.sensor_noise_variance)?;
        out.set_item("out_of_band_noise_variance", d.out_of_band_noise_variance)?;
        out.set_item("gtls_skipped", d.gtls_skipped)?;
        out.set_item("gtls_passes", d.gtls_passes)?;
        out.set_item("noise_variance", d.noise_variance.clone().into_pyarray(py))?;
        Ok(out)
    }
}

/// Fit one record (`u`, `y` float64, one dimension, equal lengths; checked by the Python
/// layer, NaN and lengths here) with the resolved `options`.
#[pyfunction]
fn fit(
    py: Python<'_>,
    u: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    ts: f64,
    options: Options,
) -> PyResult<Fitted> {
    let (u, y) = (u.as_slice()?, y.as_slice()?);
    py.detach(|| {
        options
            .estimator()
            .and_then(|e| checked_fit(&e, &options, (u, y, ts)))
    })
    .map_err(err)
}

/// Fit many records `(u, y, ts)` in parallel on the machine's cores (rayon): one `Fitted`
/// or one `LtvidError` per record, in order.
#[pyfunction]
fn fit_many(
    py: Python<'_>,
    records: Vec<(PyReadonlyArray1<'_, f64>, PyReadonlyArray1<'_, f64>, f64)>,
    options: Options,
) -> PyResult<Vec<Py<PyAny>>> {
    let o = options;
    let slices: Vec<(&[f64], &[f64], f64)> = records
        .iter()
        .map(|(u, y, ts)| Ok((u.as_slice()?, y.as_slice()?, *ts)))
        .collect::<PyResult<_>>()?;
    // Built once: a bad option is every record's error.
    let estimator = o.estimator();
    let results: Vec<Result<Fitted, String>> = py.detach(|| {
        slices
            .par_iter()
            .map(|(u, y, ts)| match &estimator {
                Ok(e) => checked_fit(e, &o, (u, y, *ts)),
                Err(message) => Err(message.clone()),
            })
            .collect()
    });
    results
        .into_iter()
        .map(|r| match r {
            Ok(fitted) => Ok(Py::new(py, fitted)?.into_any()),
            Err(message) => Ok(LtvidError::new_err(message).into_value(py).into_any()),
        })
        .collect()
}

/// A multisine sampled at `sample_rate_hz` for `samples` samples (low crest factor by the
/// crates' optimisation): `(t, u)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (period_s, band_hz, rms, samples, sample_rate_hz, lines, selection, phases, seed))]
fn multisine<'py>(
    py: Python<'py>,
    period_s: f64,
    band_hz: (f64, f64),
    rms: f64,
    samples: usize,
    sample_rate_hz: f64,
    lines: Option<usize>,
    selection: String,
    phases: String,
    seed: u64,
) -> PyResult<Vectors<'py>> {
    let mut spec = MultisineSpec::new(period_s, [band_hz.0, band_hz.1], rms);
    spec.lines = lines;
    spec.selection = parse_enum("selection", &selection).map_err(err)?;
    spec.phases = parse_enum("phases", &phases).map_err(err)?;
    spec.seed = seed;
    spec.sample_rate_hz = sample_rate_hz;
    let u = py
        .detach(|| spec.design().map(|m| m.sample(sample_rate_hz, samples)))
        .map_err(err)?;
    let t: Vec<f64> = (0..samples).map(|k| k as f64 / sample_rate_hz).collect();
    Ok((t.into_pyarray(py), u.into_pyarray(py)))
}

/// Linear plus `K` (co)sines removed from `x` (`terms`: a number, or `None` for BIC up to
/// `max_terms`): `(detrended, trend, K)`.
#[pyfunction]
#[pyo3(signature = (x, ts, terms, max_terms, lowest_excited_hz))]
fn detrend<'py>(
    py: Python<'py>,
    x: PyReadonlyArray1<'py, f64>,
    ts: f64,
    terms: Option<usize>,
    max_terms: usize,
    lowest_excited_hz: Option<f64>,
) -> PyResult<(Vector<'py>, Vector<'py>, usize)> {
    let x = x.as_slice()?;
    let terms = terms.map_or(TrendTerms::Auto { max: max_terms }, TrendTerms::Fixed);
    let d = py
        .detach(|| ltvid::signals::detrend(x, ts, terms, lowest_excited_hz))
        .map_err(err)?;
    Ok((
        d.detrended.into_pyarray(py),
        d.trend.into_pyarray(py),
        d.terms,
    ))
}

/// Run an experiment file as `ltvid run` does (outputs staged into its `[output] dir`, or
/// `out`): `(summary.json's text, output directory)`.
#[pyfunction]
#[pyo3(signature = (path, out = None))]
fn run(
    py: Python<'_>,
    path: std::path::PathBuf,
    out: Option<std::path::PathBuf>,
) -> PyResult<(String, String)> {
    py.detach(|| {
        let config = ltvid::pipeline::ExperimentConfig::read(&path).map_err(err)?;
        let dir = out.unwrap_or_else(|| config.output_dir());
        if config.records().len() > 1 {
            // Several records: each run beside `dir`, one model from all in it.
            ltvid::pipeline::pool::outputs::run_records(
                &config,
                &dir,
                &|record: &ltvid::pipeline::ExperimentConfig, record_dir: &std::path::Path| {
                    let run = ltvid::pipeline::run_experiment(record, &mut |_| {})?;
                    ltvid::pipeline::outputs::write_outputs(
                        &run,
                        record_dir,
                        record.analysis.figures,
                    )?;
                    Ok::<_, ltvid::pipeline::PipelineError>(run)
                },
            )
            .map_err(err)?;
            let summary = std::fs::read_to_string(dir.join("summary.json")).map_err(err)?;
            return Ok((summary, dir.display().to_string()));
        }
        ltvid::pipeline::outputs::staging::check_target(
            &dir,
            &config.inputs(),
            ltvid::pipeline::outputs::staging::OutputKind::Run,
        )
        .map_err(err)?;
        let result = ltvid::pipeline::run_experiment(&config, &mut |_| {}).map_err(err)?;
        ltvid::pipeline::outputs::write_outputs(&result, &dir, config.analysis.figures)
            .map_err(err)?;
        let summary = std::fs::read_to_string(dir.join("summary.json")).map_err(err)?;
        Ok((summary, dir.display().to_string()))
    })
}

/// Run an experiment (`experiment_json`: its TOML tables as JSON, `[data]` naming the
/// columns) on a record from memory, as `ltvid run` on a CSV but writing nothing:
/// summary.json's text (warnings, fits, the structure search, baselines, ...).
#[pyfunction]
#[pyo3(signature = (u, y, ts, experiment_json, reference = None, scheduling = None, scheduling_second = None))]
#[allow(clippy::too_many_arguments)]
fn run_record(
    py: Python<'_>,
    u: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    ts: f64,
    experiment_json: &str,
    reference: Option<PyReadonlyArray1<'_, f64>>,
    scheduling: Option<PyReadonlyArray1<'_, f64>>,
    scheduling_second: Option<PyReadonlyArray1<'_, f64>>,
) -> PyResult<String> {
    let value: toml::Value = serde_json::from_str(experiment_json).map_err(err)?;
    let text = toml::to_string(&value).map_err(err)?;
    let record = ltvid::pipeline::run::memory::MemoryRecord {
        ts,
        u: u.as_slice()?.to_vec(),
        y: y.as_slice()?.to_vec(),
        reference: reference
            .map(|r| r.as_slice().map(<[f64]>::to_vec))
            .transpose()?,
        scheduling: scheduling
            .map(|s| s.as_slice().map(<[f64]>::to_vec))
            .transpose()?,
        scheduling_second: scheduling_second
            .map(|s| s.as_slice().map(<[f64]>::to_vec))
            .transpose()?,
    };
    py.detach(|| {
        let cwd = std::env::current_dir().unwrap_or_default();
        let config = ltvid::pipeline::ExperimentConfig::from_toml(&text, "the experiment", &cwd)
            .map_err(|e| err(key_path::with_key_path(&e.to_string(), &text)))?;
        let result =
            ltvid::pipeline::run::memory::run_record(&config, record, &mut |_| {}).map_err(err)?;
        Ok(ltvid::pipeline::outputs::summary_json(&result, 0.0))
    })
}

/// The compiled part of the `ltvid` package.
#[pymodule]
fn _ltvid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("LtvidError", m.py().get_type::<LtvidError>())?;
    m.add_class::<Fitted>()?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit_many, m)?)?;
    m.add_function(wrap_pyfunction!(multisine, m)?)?;
    m.add_function(wrap_pyfunction!(detrend, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(run_record, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
