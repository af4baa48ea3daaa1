//! The sweep's figures, one per measure (`figure_MEASURE.png`), averaged
//! over seeds: a heat map when two parameters are swept on a grid, a line
//! plot (one line per seed) when one is. Other sweeps get none.

use super::spec::{Checked, Mode};
use super::table::{Columns, Row};
use super::SweepError;
use crate::draw::{heat_map, line_plot};
use crate::render::{Colormap, HeatMap};
use std::path::Path;

/// The distinct numeric values of parameter `k`, sorted, or `None` when
/// one is not a number.
fn axis(rows: &[Row], k: usize) -> Option<Vec<f64>> {
    let mut xs = Vec::new();
    for r in rows {
        let x = r.values[k].as_f64()?;
        if !xs.contains(&x) {
            xs.push(x);
        }
    }
    xs.sort_by(f64::total_cmp);
    Some(xs)
}

/// Draws the figures of a complete table.
pub fn draw(out: &Path, c: &Checked, cols: &Columns, rows: &[Row]) -> Result<(), SweepError> {
    if c.spec.mode != Mode::Grid || rows.is_empty() {
        return Ok(());
    }
    for (m, name) in cols.measures.iter().enumerate() {
        let path = out.join(format!("figure_{}.png", file_safe(name)));
        match cols.params.len() {
            1 => {
                let Some(xs) = axis(rows, 0) else { continue };
                let series: Vec<(String, Vec<(f64, f64)>)> = c
                    .seeds
                    .iter()
                    .map(|&s| {
                        let pts = xs
                            .iter()
                            .filter_map(|&x| {
                                rows.iter()
                                    .find(|r| r.seed == s && r.values[0].as_f64() == Some(x))
                                    .map(|r| (x, r.measures[m]))
                            })
                            .collect();
                        (format!("seed {s}"), pts)
                    })
                    .collect();
                line_plot(&path, name, &cols.params[0], name, &series)?;
            }
            2 => {
                let (Some(xs), Some(ys)) = (axis(rows, 0), axis(rows, 1)) else {
                    continue;
                };
                let mut values = Vec::with_capacity(xs.len() * ys.len());
                for &y in &ys {
                    for &x in &xs {
                        let v: Vec<f64> = rows
                            .iter()
                            .filter(|r| {
                                r.values[0].as_f64() == Some(x) && r.values[1].as_f64() == Some(y)
                            })
                            .map(|r| r.measures[m])
                            .collect();
                        values.push((v.iter().sum::<f64>() / v.len().max(1) as f64) as f32);
                    }
                }
                let h = HeatMap {
                    title: name,
                    x_label: &cols.params[0],
                    y_label: &cols.params[1],
                    value_label: name,
                    values: &values,
                    cols: xs.len(),
                    rows: ys.len(),
                    x_range: (xs[0], xs[xs.len() - 1]),
                    y_range: (ys[0], ys[ys.len() - 1]),
                    colormap: Colormap::Viridis,
                    range: None,
                };
                heat_map(&path, &h)?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// A measure name as a file name part.
fn file_safe(name: &str) -> String {
    name.chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                ch
            } else {
                '_'
            }
        })
        .collect()
}
