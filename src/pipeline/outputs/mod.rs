//! Output files of a run, written run-atomically through [`Staging`]: a failed run leaves
//! the previous outputs intact (every file, figures included), and a run that writes fewer
//! files leaves none of the old ones behind.

pub(crate) mod manifest;
pub mod report;
pub mod staging;
pub(crate) mod summary;

use std::path::{Path, PathBuf};

use crate::pipeline::PipelineError;
use crate::pipeline::figures;
use crate::pipeline::outputs::report::report;
pub use crate::pipeline::outputs::staging::{OutputKind, Staging};
use crate::pipeline::run::RunOutput;
pub use crate::pipeline::table::{csv, names};

/// `truth.csv`: `t,a0,a1,a2,y_slow,a0_raw,a1_raw,a2_raw`.
pub fn truth_csv(t: &[f64], truth: &ltvid_sim::Truth) -> Result<Vec<u8>, PipelineError> {
    let header = names(&[
        "t", "a0", "a1", "a2", "y_slow", "a0_raw", "a1_raw", "a2_raw",
    ]);
    let rows = (0..t.len()).map(|i| {
        vec![
            t[i],
            truth.coefficients[0][i],
            truth.coefficients[1][i],
            truth.coefficients[2][i],
            truth.y_slow[i],
            truth.coefficients_raw[0][i],
            truth.coefficients_raw[1][i],
            truth.coefficients_raw[2][i],
        ]
    });
    csv(&header, rows)
}

/// Write every output of `run` into `dir` (run-atomically, see [`Staging`]); returns the
/// paths written and the time the figures took (ms). With `with_figures = false` the
/// SVG/PNG figures are skipped.
pub fn write_outputs(
    run: &RunOutput,
    dir: &Path,
    with_figures: bool,
) -> Result<(Vec<PathBuf>, f64), PipelineError> {
    let mut staging = Staging::new(dir, &run.inputs, OutputKind::Run)?;
    staging.write("data.csv", &data_csv(run)?)?;
    if let Some(truth) = &run.truth {
        staging.write("truth.csv", &truth_csv(&run.t, &truth.truth)?)?;
    }
    staging.write("coefficients.csv", &coefficients_csv(run)?)?;
    staging.write("poles.csv", &poles_csv(run)?)?;
    if !run.zeros.is_empty() {
        staging.write("zeros.csv", &zeros_csv(run)?)?;
    }
    if !run.impedance_truth.is_empty() {
        staging.write(
            "truth_impedance.csv",
            &truth_impedance_csv(&run.impedance_truth)?,
        )?;
    }
    if !run.impedance.is_empty() {
        staging.write("impedance.csv", &impedance_csv(run)?)?;
    }
    if let Some(model) = &run.lpv_model {
        staging.write("lpv.json", model.to_json().as_bytes())?;
    }
    if let Some(whole) = &run.whole_output {
        staging.write("whole_output.csv", &whole.csv(run.ts, &run.y)?)?;
        if let Some((header, rows, _)) = &whole.circuit {
            let table = crate::pipeline::analyse::circuit::circuit_csv(header, rows)?;
            staging.write("ecm_table.csv", &table)?;
        }
    }
    if run.baseline.is_some() || run.nonparametric.is_some() {
        staging.write(
            "baseline.csv",
            &crate::pipeline::baselines::outputs::baseline_csv(
                run.baseline.as_ref(),
                run.nonparametric.as_ref(),
            )?,
        )?;
    }
    let figure_start = std::time::Instant::now();
    let mut figure_names = Vec::new();
    if with_figures {
        for (stem, figure) in figures::paper_figures(run) {
            let path = staging.dir().join(&stem);
            ltvid_analysis::write_figure(&path, &figure)
                .map_err(|source| PipelineError::Figure { path, source })?;
            figure_names.push(stem);
        }
    }
    let figures_ms = figure_start.elapsed().as_secs_f64() * 1e3;
    staging.write("summary.json", summary_json(run, figures_ms).as_bytes())?;
    staging.write("report.md", report(run, &figure_names).as_bytes())?;
    Ok((staging.commit()?, figures_ms))
}

/// `data.csv`: `t,u,y`, `r` when simulated, `u_trend,y_trend` when detrended.
fn data_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let n = run.t.len();
    let mut header = names(&["t", "u", "y"]);
    if run.truth.is_some() {
        header.push("r".into());
    }
    if run.trends.is_some() {
        header.extend(names(&["u_trend", "y_trend"]));
    }
    let rows = (0..n).map(|i| {
        let mut row = vec![run.t[i], run.u[i], run.y[i]];
        if let Some(truth) = &run.truth {
            row.push(truth.r[i]);
        }
        if let Some((ut, yt)) = &run.trends {
            row.extend([ut[i], yt[i]]);
        }
        row
    });
    csv(&header, rows)
}

/// `coefficients.csv`: `t`, every coefficient, then their posterior std.
fn coefficients_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string()];
    header.extend(run.coefficients.iter().map(|c| c.0.clone()));
    header.extend(run.coefficients.iter().map(|c| format!("{}_std", c.0)));
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        row.extend(run.coefficients.iter().map(|c| c.1[g]));
        row.extend(run.coefficients.iter().map(|c| c.2[g]));
        row
    });
    csv(&header, rows)
}

/// `poles.csv`: `t`, the tracked frozen poles, their std, and the truth when simulated.
fn poles_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let branches = run.poles.branches.len();
    let mut header = vec!["t".to_string()];
    for b in 1..=branches {
        header.extend([format!("p{b}_re"), format!("p{b}_im")]);
    }
    for b in 1..=branches {
        header.extend([format!("p{b}_re_std"), format!("p{b}_im_std")]);
    }
    if run.truth.is_some() {
        for b in 1..=2 {
            header.extend([format!("true_p{b}_re"), format!("true_p{b}_im")]);
        }
    }
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        for b in 0..branches {
            row.extend([run.poles.branches[b][g].re, run.poles.branches[b][g].im]);
        }
        for b in 0..branches {
            row.extend([run.poles.std_re[b][g], run.poles.std_im[b][g]]);
        }
        if let Some(truth) = &run.truth {
            for p in truth.truth.poles[*i] {
                row.extend([p.re, p.im]);
            }
        }
        row
    });
    csv(&header, rows)
}

/// `impedance.csv`: `t,f_hz,re,im,re_std,im_std,misfit_std` of the frozen response (the
/// posterior std of each part, and the model misfit's std per part).
fn impedance_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let header = names(&["t", "f_hz", "re", "im", "re_std", "im_std", "misfit_std"]);
    let rows = run
        .impedance
        .iter()
        .zip(&run.impedance_misfit_std)
        .map(|(v, m)| {
            vec![
                v.t_s, v.f_hz, v.value.re, v.value.im, v.std_re, v.std_im, *m,
            ]
        });
    csv(&header, rows)
}

/// `truth_impedance.csv`: `t,f_hz,re,im` of a simulated battery's frozen response, in the
/// sign convention of `impedance.csv`.
pub fn truth_impedance_csv(
    truth: &[(f64, f64, num_complex::Complex64)],
) -> Result<Vec<u8>, PipelineError> {
    let header = names(&["t", "f_hz", "re", "im"]);
    csv(
        &header,
        truth.iter().map(|(t, f, z)| vec![*t, *f, z.re, z.im]),
    )
}

/// `zeros.csv`: `t` and the tracked frozen zeros (`nb >= 1`).
fn zeros_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string()];
    for b in 1..=run.zeros.len() {
        header.extend([format!("z{b}_re"), format!("z{b}_im")]);
    }
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        for branch in &run.zeros {
            row.extend([branch[g].re, branch[g].im]);
        }
        row
    });
    csv(&header, rows)
}

pub use crate::pipeline::outputs::summary::summary_json;
