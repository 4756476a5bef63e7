//! The baselines' outputs: `baseline.csv`, summary.json's `baseline` and report.md's
//! section (`crate::pipeline::baselines`, `crate::pipeline::baselines::nonparametric`).

use crate::pipeline::PipelineError;
use crate::pipeline::baselines::WindowBaseline;

/// `baseline.csv`: `method,window,t,quantity,f_hz,value,std` in long format: a window's
/// coefficient (`f_hz` empty), or the real or imaginary part (`re`, `im`) of the
/// nonparametric response at a line.
pub(crate) fn baseline_csv(
    windows: Option<&WindowBaseline>,
    nonparametric: Option<&crate::pipeline::baselines::nonparametric::NonparametricBaseline>,
) -> Result<Vec<u8>, PipelineError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let io = |source: csv::Error| PipelineError::Csv {
        context: "writing a table".into(),
        source,
    };
    writer
        .write_record(["method", "window", "t", "quantity", "f_hz", "value", "std"])
        .map_err(io)?;
    // As `table::csv` writes numbers: the shortest decimal that reads back to the value.
    let number = |v: f64| ryu::Buffer::new().format(v).to_string();
    for length in windows.iter().flat_map(|w| &w.lengths) {
        for fit in &length.fits {
            for (name, value, std) in &fit.coefficients {
                writer
                    .write_record([
                        "windows".to_string(),
                        format!("T/{}", length.divisor),
                        number(fit.t_center_s),
                        name.clone(),
                        String::new(),
                        number(*value),
                        number(*std),
                    ])
                    .map_err(io)?;
            }
        }
    }
    if let Some(np) = nonparametric {
        for p in &np.points {
            for (part, value, std) in [("re", p.value.re, p.std_re), ("im", p.value.im, p.std_im)] {
                writer
                    .write_record([
                        "nonparametric".to_string(),
                        format!("degree {}", np.degree),
                        number(p.t_s),
                        part.to_string(),
                        number(p.f_hz),
                        number(value),
                        number(std),
                    ])
                    .map_err(io)?;
            }
        }
    }
    writer.into_inner().map_err(|e| io(e.into_error().into()))
}

/// summary.json's `baseline`: per window length its count, failures and errors; the
/// nonparametric response's degree, periods, coverage and errors next to the LTV ones.
pub(crate) fn to_json(
    windows: Option<&WindowBaseline>,
    nonparametric: Option<&crate::pipeline::baselines::nonparametric::NonparametricBaseline>,
) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = windows
        .iter()
        .flat_map(|w| &w.lengths)
        .map(|l| {
            let errors: serde_json::Map<String, serde_json::Value> = l
                .errors
                .iter()
                .map(|(name, e)| (name.clone(), serde_json::json!(e)))
                .collect();
            serde_json::json!({
                "window": format!("T/{}", l.divisor),
                "length_s": l.length_s,
                "windows_fitted": l.fits.len(),
                "windows_failed": l.failed.len(),
                "first_failure": l.failed.first().map(|f| f.1.clone()),
                "errors": errors,
                "impedance_error_median": l.impedance_errors.map(|e| e[0]),
                "impedance_error_max": l.impedance_errors.map(|e| e[1]),
                "poles_median": l.poles_median,
                "agreement_with_ltv": l
                    .agreement
                    .iter()
                    .map(|(name, d)| (name.clone(), serde_json::json!(d)))
                    .collect::<serde_json::Map<String, serde_json::Value>>(),
            })
        })
        .collect();
    let nonparametric = nonparametric.map(|np| {
        let errors: Vec<serde_json::Value> = np
            .errors
            .iter()
            .map(|e| {
                serde_json::json!({
                    "t": e.t_s,
                    "nonparametric_median": e.nonparametric[0],
                    "nonparametric_max": e.nonparametric[1],
                    "ltv_median": e.ltv[0],
                    "ltv_max": e.ltv[1],
                })
            })
            .collect();
        serde_json::json!({
            "degree": np.degree,
            "periods": np.periods,
            "points": np.points.len(),
            "coverage_2sigma": np.coverage,
            "errors": errors,
        })
    });
    serde_json::json!({ "windows": rows, "nonparametric": nonparametric })
}

/// report.md's section: per window length the windows fitted and, on a simulation, each
/// coefficient's error next to the LTV estimate's (`ltv_errors`: `(name, error, varying)`).
pub(crate) fn report_section(
    baseline: &WindowBaseline,
    ltv_errors: Option<&[(String, f64, bool)]>,
    ltv_impedance: Option<[f64; 2]>,
    ltv_poles: Option<f64>,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let names: Vec<String> = baseline
        .lengths
        .iter()
        .flat_map(|l| l.errors.iter().map(|(n, _)| n.clone()))
        .fold(Vec::new(), |mut acc, n| {
            if !acc.contains(&n) {
                acc.push(n);
            }
            acc
        });
    let _ = writeln!(
        s,
        "\n## Baseline: frozen LTI models on windows (`baseline.csv`, docs/method.md \"Baselines\")\n\nEach window (half overlap) fitted by the same estimator with no varying coefficient; its coefficients taken at the window's centre. Errors as for the LTV estimate: a varying coefficient's RMS over the middle 80 % relative to max |truth|, a constant's relative error.\n"
    );
    s.push_str(&errors_table(baseline, &names, ltv_errors, ltv_impedance));
    s.push_str(&report_notes(baseline, ltv_poles));
    s
}

/// The report's table of the windows' errors (and frozen-response errors) beside the LTV's.
fn errors_table(
    baseline: &WindowBaseline,
    names: &[String],
    ltv_errors: Option<&[(String, f64, bool)]>,
    ltv_impedance: Option<[f64; 2]>,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let impedance = baseline
        .lengths
        .iter()
        .any(|l| l.impedance_errors.is_some());
    let mut header: String = names.iter().map(|n| format!(" {n} error |")).collect();
    if impedance {
        header.push_str(" frozen response error, median / max |");
    }
    let columns = names.len() + usize::from(impedance);
    let _ = writeln!(
        s,
        "| model | windows fitted (failed) |{header}\n|---|---|{}",
        "---|".repeat(columns)
    );
    let impedance_cell = |e: Option<[f64; 2]>| match e {
        Some([median, max]) => format!(" {:.3} % / {:.2} % |", 100.0 * median, 100.0 * max),
        None => " - |".to_string(),
    };
    if let Some(ltv) = ltv_errors {
        let cells: String = names
            .iter()
            .map(|n| match ltv.iter().find(|e| &e.0 == n) {
                Some((_, e, _)) => format!(" {:.3} % |", 100.0 * e.abs()),
                None => " - |".to_string(),
            })
            .collect();
        let extra = if impedance {
            impedance_cell(ltv_impedance)
        } else {
            String::new()
        };
        let _ = writeln!(s, "| **LTV (this run)** | 1 record |{cells}{extra}");
    } else if impedance {
        let blanks = " - |".repeat(names.len());
        let _ = writeln!(
            s,
            "| **LTV (this run)** | 1 record |{blanks}{}",
            impedance_cell(ltv_impedance)
        );
    }
    for l in &baseline.lengths {
        let cells: String = names
            .iter()
            .map(|n| match l.errors.iter().find(|e| &e.0 == n) {
                Some((_, e)) => format!(" {:.3} % |", 100.0 * e),
                None => " - |".to_string(),
            })
            .collect();
        let extra = if impedance {
            impedance_cell(l.impedance_errors)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "| LTI on T/{} ({:.1} s) | {} ({}) |{cells}{extra}",
            l.divisor,
            l.length_s,
            l.fits.len(),
            l.failed.len()
        );
    }
    s
}

/// The report's lines on the frozen poles, the agreement with the LTV estimate and the
/// first failed window.
fn report_notes(baseline: &WindowBaseline, ltv_poles: Option<f64>) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    if let Some(ltv) = ltv_poles {
        let cells: Vec<String> = baseline
            .lengths
            .iter()
            .filter_map(|l| {
                l.poles_median
                    .map(|p| format!("T/{} {:.2} %", l.divisor, 100.0 * p))
            })
            .collect();
        if !cells.is_empty() {
            let _ = writeln!(
                s,
                "\nFrozen poles, median distance to the truth's / pole scale: LTV {:.2} %; windows {}.",
                100.0 * ltv,
                cells.join(", ")
            );
        }
    }
    let agreement: Vec<String> = baseline
        .lengths
        .iter()
        .map(|l| {
            let parts: Vec<String> = l
                .agreement
                .iter()
                .map(|(name, d)| format!("{name} {:.2} %", 100.0 * d))
                .collect();
            format!("T/{}: {}", l.divisor, parts.join(", "))
        })
        .collect();
    let _ = writeln!(
        s,
        "\nAgreement with the LTV estimate (measured data too): RMS over the windows' centres of the window's value minus the LTV one, relative to max |LTV|: {}.",
        agreement.join("; ")
    );
    if let Some(first) = baseline.lengths.iter().find_map(|l| l.failed.first()) {
        let _ = writeln!(
            s,
            "\nFirst failed window (centre {:.1} s): {}",
            first.0, first.1
        );
    }
    s
}
