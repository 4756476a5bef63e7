//! `cargo xtask multisine SPEC --out DIR`: design a multisine and write it.

use std::path::Path;

use anyhow::{Context, Result};
use ltvid_signals::{Multisine, MultisineSpec, crest_factor};

use ltvid::pipeline::outputs::{OutputKind, Staging, csv, names};

/// Read a multisine spec (unknown keys are errors).
pub fn read_spec(path: &Path) -> Result<MultisineSpec> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}: invalid multisine spec", path.display()))
}

/// Design the multisine of `spec_path` and write `multisine.csv` and `lines.csv` to `out`.
pub fn run(spec_path: &Path, out: &Path, periods: usize) -> Result<()> {
    let spec = read_spec(spec_path)?;
    let multisine = spec
        .design()
        .with_context(|| format!("{}: cannot design the multisine", spec_path.display()))?;
    write(&multisine, &spec, out, periods, spec_path)?;
    print_summary(&multisine, &spec);
    Ok(())
}

fn write(
    multisine: &Multisine,
    spec: &MultisineSpec,
    out: &Path,
    periods: usize,
    spec_path: &Path,
) -> Result<()> {
    anyhow::ensure!(periods >= 1, "--periods must be at least 1");
    let per_period = (spec.period_s * spec.sample_rate_hz).round() as usize;
    let n = per_period as f64 * periods as f64;
    anyhow::ensure!(
        n <= ltvid::sim::error::MAX_SAMPLES,
        "--periods {periods} would write {n:.3e} samples, above the limit {:.0e}",
        ltvid::sim::error::MAX_SAMPLES
    );
    let n = n as usize;
    let r = multisine.sample(spec.sample_rate_hz, n);
    let mut staged = Staging::new(out, &[spec_path.to_path_buf()], OutputKind::Multisine)?;
    staged.write(
        "multisine.csv",
        &csv(
            &names(&["t", "r"]),
            r.iter()
                .enumerate()
                .map(|(i, v)| vec![i as f64 / spec.sample_rate_hz, *v]),
        )?,
    )?;
    staged.write(
        "lines.csv",
        &csv(
            &names(&["f_hz", "amplitude", "phase_rad"]),
            multisine
                .lines()
                .iter()
                .map(|l| vec![l.f_hz, l.amplitude, l.phase_rad]),
        )?,
    )?;
    staged.commit()?;
    println!(
        "wrote {} and {}",
        out.join("multisine.csv").display(),
        out.join("lines.csv").display()
    );
    Ok(())
}

fn print_summary(multisine: &Multisine, spec: &MultisineSpec) {
    let per_period = (spec.period_s * spec.sample_rate_hz).round() as usize;
    let sampled = multisine.sample(spec.sample_rate_hz, per_period);
    let rms = (sampled.iter().map(|v| v * v).sum::<f64>() / sampled.len() as f64).sqrt();
    println!(
        "{} lines in [{}, {}] Hz, period {} s, RMS {:.6}, crest factor {:.3} (phases: {:?}, at {} Hz)",
        multisine.lines().len(),
        spec.band_hz[0],
        spec.band_hz[1],
        spec.period_s,
        rms,
        crest_factor(&sampled),
        spec.phases,
        spec.sample_rate_hz
    );
}

/// The crest factors of the paper's multisines for every phase method (what
/// `docs/benchmarks.md` records).
pub fn crest_factors() -> Result<()> {
    println!("Crest factors at 100 Hz (random / Schroeder / optimised):");
    let cases: [(&str, &str); 3] = [
        ("dense: all 400 lines in [0.01, 4] Hz, T = 100 s", "all"),
        ("odd: 200 odd lines in [0.01, 4] Hz, T = 100 s", "odd"),
        (
            "paper's pendulum: 150 random lines in [0.01, 4] Hz",
            "random",
        ),
    ];
    for (label, selection) in cases {
        let mut factors = Vec::new();
        for phases in ["random", "schroeder", "optimised"] {
            let spec: MultisineSpec = toml::from_str(&format!(
                "period_s = 100.0\nband_hz = [0.01, 4.0]\nrms = 0.0628\nselection = \"{selection}\"\nlines = 150\nphases = \"{phases}\"\n"
            ))?;
            factors.push(spec.design()?.crest_factor(100.0));
        }
        println!(
            "  {label:55} {:.3} / {:.3} / {:.3}",
            factors[0], factors[1], factors[2]
        );
    }
    Ok(())
}
