//! A cross-validated linear readout (ridge regression) and the share of a
//! signal's variance that a reference explains: the statistics of the
//! neurobot2 controls, in f64, deterministic.

/// Folds of the cross-validation; each is one contiguous stretch of time,
/// so that neighbouring (correlated) samples do not sit on both sides.
pub const FOLDS: usize = 5;
/// Ridge penalty per training sample on standardised features, fixed
/// before any run.
pub const RIDGE: f64 = 1e-2;
/// Samples left out of the training set on each side of the held-out
/// fold, so that the readout is not fitted on the held-out fold's
/// neighbours in time (one oscillator period of visual updates).
pub const GAP: usize = 100;
/// Features whose training sd is below it (output units) are left out.
pub const MIN_SD: f64 = 1e-3;

/// Solves `a x = b` for a symmetric positive definite `a` (`n x n`, row
/// major) by Cholesky; `None` when `a` is not positive definite.
pub fn cholesky_solve(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                let d = a[i * n + i] - s;
                if d <= 0.0 || !d.is_finite() {
                    return None;
                }
                l[i * n + i] = d.sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    let mut y = vec![0.0; n];
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * y[k]).sum();
        y[i] = (b[i] - s) / l[i * n + i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * x[k]).sum();
        x[i] = (y[i] - s) / l[i * n + i];
    }
    Some(x)
}

/// Ridge fit on the rows `train` of `x` (samples x features) to `y`,
/// features standardised on those rows; returns a predictor.
fn fit(x: &[Vec<f64>], y: &[f64], train: &[usize]) -> impl Fn(&[f64]) -> f64 {
    let p = x.first().map_or(0, |r| r.len());
    let n = train.len().max(1) as f64;
    let mut mu = vec![0.0; p];
    let mut sd = vec![0.0; p];
    for &i in train {
        for (m, v) in mu.iter_mut().zip(&x[i]) {
            *m += v / n;
        }
    }
    for &i in train {
        for ((s, v), m) in sd.iter_mut().zip(&x[i]).zip(&mu) {
            *s += (v - m) * (v - m) / n;
        }
    }
    // A feature that barely moves in the training folds (sd below
    // MIN_SD) is dropped: standardising it would blow up whatever it does
    // in the held-out fold.
    let sd: Vec<f64> = sd
        .iter()
        .map(|s| if s.sqrt() >= MIN_SD { s.sqrt() } else { 0.0 })
        .collect();
    let z = move |r: &[f64]| -> Vec<f64> {
        r.iter()
            .zip(&mu)
            .zip(&sd)
            .map(|((v, m), s)| if *s > 0.0 { (v - m) / s } else { 0.0 })
            .collect()
    };
    let ym = train.iter().map(|&i| y[i]).sum::<f64>() / n;
    let z = std::rc::Rc::new(z);
    let zt = z.clone();
    let mut a = vec![0.0; p * p];
    let mut b = vec![0.0; p];
    for &i in train {
        let zi = zt(&x[i]);
        let yi = y[i] - ym;
        for r in 0..p {
            if zi[r] == 0.0 {
                continue;
            }
            b[r] += zi[r] * yi;
            for c in 0..p {
                a[r * p + c] += zi[r] * zi[c];
            }
        }
    }
    for r in 0..p {
        a[r * p + r] += RIDGE * n;
    }
    let w = cholesky_solve(&a, &b, p).unwrap_or_else(|| vec![0.0; p]);
    move |r: &[f64]| ym + z(r).iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()
}

/// One held-out fold of [`folds`]: its squared error, its squared
/// deviation from the mean of all of `y`, and the share of its samples
/// whose target lies outside the range of the training targets (where a
/// linear readout must extrapolate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fold {
    pub sse: f64,
    pub sst: f64,
    pub outside: f64,
}

/// The [`FOLDS`] contiguous folds of a ridge readout of `y` from `x`, each
/// fitted on the samples more than [`GAP`] away from it; empty when
/// there are fewer than `2 FOLDS` samples.
pub fn folds(x: &[Vec<f64>], y: &[f64]) -> Vec<Fold> {
    let n = y.len().min(x.len());
    if n < FOLDS * 2 {
        return Vec::new();
    }
    let ym = y[..n].iter().sum::<f64>() / n as f64;
    (0..FOLDS)
        .map(|f| {
            let (lo, hi) = (f * n / FOLDS, (f + 1) * n / FOLDS);
            let train: Vec<usize> = (0..n).filter(|i| *i + GAP < lo || *i >= hi + GAP).collect();
            let predict = fit(x, y, &train);
            let (tlo, thi) = train
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &i| {
                    (a.min(y[i]), b.max(y[i]))
                });
            let outside = (lo..hi).filter(|&i| y[i] < tlo || y[i] > thi).count();
            Fold {
                sse: (lo..hi).map(|i| (y[i] - predict(&x[i])).powi(2)).sum(),
                sst: (lo..hi).map(|i| (y[i] - ym).powi(2)).sum(),
                outside: outside as f64 / (hi - lo).max(1) as f64,
            }
        })
        .collect()
}

/// Out-of-fold `R^2 = 1 - SSE / SST` of a ridge readout of `y` from `x`
/// over the [`folds`] (SST about the mean of all of `y`); 0 when `y` does
/// not vary or there are fewer samples than folds.
pub fn cross_validated_r2(x: &[Vec<f64>], y: &[f64]) -> f64 {
    let f = folds(x, y);
    let sst: f64 = f.iter().map(|f| f.sst).sum();
    if sst <= 0.0 {
        return 0.0;
    }
    1.0 - f.iter().map(|f| f.sse).sum::<f64>() / sst
}

/// The share of the variance of the signals `s[k][t]` (pooled over `k`)
/// that a least-squares fit on `[1, sin, cos]` of a period-`period` phase
/// at the cycles `t_k` leaves unexplained: `sum SSE / sum SST`, in [0, 1];
/// 1 when nothing varies (there is then nothing the reference explains).
pub fn unexplained_by_period(signals: &[Vec<f64>], cycles: &[u64], period: f64) -> f64 {
    let basis: Vec<[f64; 3]> = cycles
        .iter()
        .map(|&t| {
            let ph = 2.0 * std::f64::consts::PI * (t as f64 % period) / period;
            [1.0, ph.sin(), ph.cos()]
        })
        .collect();
    let (mut sse, mut sst) = (0.0, 0.0);
    for s in signals {
        let n = s.len().min(basis.len());
        let mut a = [0.0; 9];
        let mut b = [0.0; 3];
        for t in 0..n {
            for r in 0..3 {
                b[r] += basis[t][r] * s[t];
                for c in 0..3 {
                    a[r * 3 + c] += basis[t][r] * basis[t][c];
                }
            }
        }
        let m = s[..n].iter().sum::<f64>() / n.max(1) as f64;
        let tot: f64 = s[..n].iter().map(|v| (v - m) * (v - m)).sum();
        let w = cholesky_solve(&a, &b, 3).unwrap_or([m, 0.0, 0.0].to_vec());
        let res: f64 = (0..n)
            .map(|t| {
                let f: f64 = (0..3).map(|r| w[r] * basis[t][r]).sum();
                (s[t] - f).powi(2)
            })
            .sum();
        sse += res.min(tot);
        sst += tot;
    }
    if sst > 0.0 {
        (sse / sst).clamp(0.0, 1.0)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_signal_is_read_out_and_noise_is_not() {
        // y = 2 x0 - x1 over a random-looking but fixed design.
        let x: Vec<Vec<f64>> = (0..400)
            .map(|i| {
                let a = ((i * 37) % 101) as f64 / 101.0;
                let b = ((i * 53) % 97) as f64 / 97.0;
                vec![a, b, ((i * 11) % 13) as f64]
            })
            .collect();
        let y: Vec<f64> = x.iter().map(|r| 2.0 * r[0] - r[1]).collect();
        assert!(cross_validated_r2(&x, &y) > 0.99);
        // A target unrelated to the features reads out at about 0 or below.
        let noise: Vec<f64> = (0..400).map(|i| ((i * 7919) % 1009) as f64).collect();
        assert!(cross_validated_r2(&x, &noise) < 0.1);
    }

    #[test]
    fn the_period_explains_a_sine_and_not_a_ramp() {
        let t: Vec<u64> = (0..800).collect();
        let sine: Vec<f64> = t
            .iter()
            .map(|&t| 0.5 + 0.3 * (2.0 * std::f64::consts::PI * t as f64 / 200.0 + 1.0).sin())
            .collect();
        assert!(unexplained_by_period(std::slice::from_ref(&sine), &t, 200.0) < 1e-9);
        // The wrong period does not explain it.
        assert!(unexplained_by_period(&[sine], &t, 77.0) > 0.5);
        let ramp: Vec<f64> = t.iter().map(|&t| t as f64).collect();
        assert!(unexplained_by_period(&[ramp], &t, 200.0) > 0.9);
    }
}
