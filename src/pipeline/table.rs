//! The CSV table every output file is written as: a header and rows of numbers, each the
//! shortest decimal that reads back to the same `f64`.

use crate::pipeline::PipelineError;

/// A CSV document from a header and rows of numbers, each the shortest decimal that reads
/// back to the same `f64` (`ryu`; `NaN`, `inf` and `-inf` for the non-finite).
pub fn csv(
    header: &[String],
    rows: impl Iterator<Item = Vec<f64>>,
) -> Result<Vec<u8>, PipelineError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let io = |source: csv::Error| PipelineError::Csv {
        context: "writing a table".into(),
        source,
    };
    writer.write_record(header).map_err(io)?;
    let mut buffer = ryu::Buffer::new();
    for row in rows {
        for v in &row {
            writer.write_field(buffer.format(*v)).map_err(io)?;
        }
        writer.write_record(None::<&[u8]>).map_err(io)?;
    }
    writer.into_inner().map_err(|e| io(e.into_error().into()))
}

/// Column names from string literals.
pub fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}
