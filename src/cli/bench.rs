//! `nsp bench`: engine timings as a table or JSON rows.

use super::{out, InputError};
use crate::BenchArgs;

/// Times the models on the engines and prints the table or JSON rows.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let BenchArgs {
        models,
        engines,
        cycles,
        warmup,
        json,
        profile,
        batch,
        kernel,
        layout,
        narrow_columns,
    } = a;
    use nsp::engine::parallel::ParallelOptions;
    if !kernel.available() {
        return Err(InputError(format!(
            "--kernel {}: this CPU lacks the features it needs",
            kernel.name()
        ))
        .into());
    }
    let cpu = ParallelOptions {
        kernel,
        sliced: !matches!(layout, crate::LayoutArg::Csr),
        narrow_slices: matches!(layout, crate::LayoutArg::Sliced),
        narrow_columns,
        ..ParallelOptions::default()
    };
    if cycles == 0 {
        return Err(InputError("--cycles: must be at least 1 (got 0)".into()).into());
    }
    let opts = nsp::bench::BenchOptions {
        models,
        engines: engines.into_iter().map(Into::into).collect(),
        cycles,
        warmup,
        profile,
        cpu,
    };
    let rows = match batch {
        Some(b) => nsp::bench::run_batch(&opts, b as usize),
        None => nsp::bench::run(&opts),
    };
    let rows = rows.map_err(|e| -> anyhow::Error {
        if e.is_input() {
            InputError(e.to_string()).into()
        } else {
            anyhow::Error::msg(e.to_string())
        }
    })?;
    if json {
        for r in &rows {
            out(&format!("{}\n", serde_json::to_string(r)?))?;
        }
    } else {
        out(&nsp::bench::table(&rows))?;
        for r in &rows {
            if let Some(p) = &r.profile {
                out(&nsp::bench::profile_table(&r.model, p))?;
            }
        }
    }
    Ok(())
}
