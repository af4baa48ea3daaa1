//! The results table: one row per run, written whole as `results.csv`
//! (the source of truth a rerun resumes from) and `results.parquet`.
//! Columns: one per parameter (its path), `seed`, one per measure,
//! `status` (`ok` for a finished run) and `seconds`.

use super::SweepError;
use serde_json::Value;
use std::path::Path;
use std::sync::Arc;

/// One run's row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The run's index in the sweep (not a column: the parameters and
    /// seed name the run).
    pub index: usize,
    pub values: Vec<Value>,
    pub seed: u64,
    pub measures: Vec<f64>,
    pub status: String,
    pub seconds: f64,
}

/// Column names of a sweep's table.
#[derive(Clone, Debug, PartialEq)]
pub struct Columns {
    pub params: Vec<String>,
    pub measures: Vec<String>,
}

impl Columns {
    pub fn header(&self) -> Vec<String> {
        let mut h = self.params.clone();
        h.push("seed".into());
        h.extend(self.measures.iter().cloned());
        h.push("status".into());
        h.push("seconds".into());
        h
    }
}

/// A parameter value as a cell: a number or string as is, anything else
/// as JSON text.
pub fn cell(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The text that names a run in a table: its parameter cells and seed.
pub fn run_key(values: &[Value], seed: u64) -> String {
    let mut k: Vec<String> = values.iter().map(cell).collect();
    k.push(seed.to_string());
    k.join("\u{1f}")
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV text, rows as given. Floats in their shortest form
/// that reads back to the same bits.
pub fn to_csv(cols: &Columns, rows: &[Row]) -> String {
    let mut out = cols
        .header()
        .iter()
        .map(|h| quote(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for r in rows {
        let mut cells: Vec<String> = r.values.iter().map(|v| quote(&cell(v))).collect();
        cells.push(r.seed.to_string());
        cells.extend(r.measures.iter().map(|m| m.to_string()));
        cells.push(quote(&r.status));
        cells.push(r.seconds.to_string());
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Splits CSV text into records of fields (quotes as [`to_csv`] writes).
pub fn parse_csv(text: &str) -> Vec<Vec<String>> {
    let mut records = Vec::new();
    let mut rec = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') => quoted = true,
            (false, ',') => rec.push(std::mem::take(&mut field)),
            (false, '\n') => {
                rec.push(std::mem::take(&mut field));
                records.push(std::mem::take(&mut rec));
            }
            (false, '\r') => {}
            (false, c) => field.push(c),
        }
    }
    if !field.is_empty() || !rec.is_empty() {
        rec.push(field);
        records.push(rec);
    }
    records
}

/// A table read back: header checked against `cols`; each row's cells
/// (parameters as text) with its parsed seed, measures, status, seconds.
pub struct ReadRow {
    pub key: String,
    pub seed: u64,
    pub measures: Vec<f64>,
    pub status: String,
    pub seconds: f64,
}

/// Reads `results.csv`; a fault names the file and line.
pub fn read_csv(path: &Path, cols: &Columns) -> Result<Vec<ReadRow>, SweepError> {
    // A FIFO or a device would wait or read for ever: only a regular file.
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(SweepError::Input(format!(
            "{}: is not a regular file",
            path.display()
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| SweepError::io(path, e))?;
    let records = parse_csv(&text);
    let bad = |line: usize, m: String| SweepError::Table {
        path: path.to_path_buf(),
        line,
        message: m,
    };
    let header = cols.header();
    if records.first() != Some(&header) {
        return Err(bad(1, format!("expected the columns {}", header.join(","))));
    }
    let np = cols.params.len();
    let nm = cols.measures.len();
    let mut rows = Vec::new();
    for (k, r) in records.iter().enumerate().skip(1) {
        if r.len() != header.len() {
            return Err(bad(
                k + 1,
                format!("{} fields, expected {}", r.len(), header.len()),
            ));
        }
        let seed: u64 = r[np]
            .parse()
            .map_err(|_| bad(k + 1, format!("seed \"{}\" is not a whole number", r[np])))?;
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| bad(k + 1, format!("\"{s}\" is not a number")))
        };
        let measures = r[np + 1..np + 1 + nm]
            .iter()
            .map(|s| num(s))
            .collect::<Result<Vec<_>, _>>()?;
        let mut key: Vec<String> = r[..np].to_vec();
        key.push(seed.to_string());
        rows.push(ReadRow {
            key: key.join("\u{1f}"),
            seed,
            measures,
            status: r[np + 1 + nm].clone(),
            seconds: num(&r[np + 2 + nm])?,
        });
    }
    Ok(rows)
}

/// Writes the table as Parquet (no compression, one row group): numeric
/// parameters and measures as DOUBLE, `seed` INT64, text as UTF-8.
pub fn write_parquet(path: &Path, cols: &Columns, rows: &[Row]) -> Result<(), SweepError> {
    let bytes = parquet_bytes(cols, rows).map_err(|e| SweepError::Parquet(e.to_string()))?;
    crate::record::outdir::write_whole(path, &bytes).map_err(|e| SweepError::Io(e.to_string()))
}

fn parquet_bytes(cols: &Columns, rows: &[Row]) -> parquet::errors::Result<Vec<u8>> {
    use parquet::basic::{ConvertedType, Repetition, Type as Physical};
    use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
    use parquet::file::properties::WriterProperties;
    use parquet::file::writer::SerializedFileWriter;
    use parquet::schema::types::Type;

    /// A column's values.
    enum Col {
        F64(Vec<f64>),
        I64(Vec<i64>),
        Text(Vec<ByteArray>),
    }
    let text = |f: &dyn Fn(&Row) -> String| {
        Col::Text(
            rows.iter()
                .map(|r| ByteArray::from(f(r).as_str()))
                .collect(),
        )
    };
    let mut data: Vec<(String, Col)> = Vec::new();
    for (k, name) in cols.params.iter().enumerate() {
        let numeric = rows.iter().all(|r| r.values[k].is_number());
        let col = if numeric {
            Col::F64(
                rows.iter()
                    .map(|r| r.values[k].as_f64().unwrap_or(f64::NAN))
                    .collect(),
            )
        } else {
            text(&|r: &Row| cell(&r.values[k]))
        };
        data.push((name.clone(), col));
    }
    data.push((
        "seed".into(),
        Col::I64(rows.iter().map(|r| r.seed as i64).collect()),
    ));
    for (k, name) in cols.measures.iter().enumerate() {
        data.push((
            name.clone(),
            Col::F64(rows.iter().map(|r| r.measures[k]).collect()),
        ));
    }
    data.push(("status".into(), text(&|r: &Row| r.status.clone())));
    data.push((
        "seconds".into(),
        Col::F64(rows.iter().map(|r| r.seconds).collect()),
    ));

    let fields = data
        .iter()
        .map(|(name, col)| {
            let b = match col {
                Col::F64(_) => Type::primitive_type_builder(name, Physical::DOUBLE),
                Col::I64(_) => Type::primitive_type_builder(name, Physical::INT64),
                Col::Text(_) => Type::primitive_type_builder(name, Physical::BYTE_ARRAY)
                    .with_converted_type(ConvertedType::UTF8),
            };
            b.with_repetition(Repetition::REQUIRED)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Arc::new(
        Type::group_type_builder("results")
            .with_fields(fields)
            .build()?,
    );
    let props = Arc::new(WriterProperties::builder().build());
    let mut buf = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut buf, schema, props)?;
    let mut group = writer.next_row_group()?;
    let mut k = 0;
    while let Some(mut col) = group.next_column()? {
        match &data[k].1 {
            Col::F64(v) => col.typed::<DoubleType>().write_batch(v, None, None)?,
            Col::I64(v) => col.typed::<Int64Type>().write_batch(v, None, None)?,
            Col::Text(v) => col.typed::<ByteArrayType>().write_batch(v, None, None)?,
        };
        col.close()?;
        k += 1;
    }
    group.close()?;
    writer.close()?;
    Ok(buf)
}
