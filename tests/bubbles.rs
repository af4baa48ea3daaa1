//! The uniform bubbles sheet's linear-stability prediction held against
//! the engine: the predicted uniform state is the one the sheet settles
//! to, and the predicted growth factor per cycle is the one a small
//! perturbation shows. Each check is also fed a wrong value to show that
//! it can fail.

use nsp::engine::Backend;
use nsp::experiments::bubbles::stability::hexagonal_spacing;
use nsp::experiments::bubbles::uniform::{self, Config};
use nsp::experiments::metrics::{
    psi6, regions_above, ring_offset, torus_displacement, torus_regions, torus_spacing,
};
use nsp::model::GrowthMode;

/// The builtin sheet without node noise, so that it stays uniform.
fn quiet_config() -> Config {
    let mut cfg = Config::builtin();
    cfg.model["areas"][1]["neuron"]["noise"]["sd"] = serde_json::json!(0.0);
    cfg
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
}

#[test]
fn the_predicted_uniform_state_is_the_one_the_sheet_reaches() {
    let cfg = quiet_config();
    let (st, onset) = uniform::predict(&cfg, 1991).unwrap();
    let a_c = onset.expect("an onset in the search range").a;
    for a in [0.5 * a_c, 0.9 * a_c] {
        let m = cfg.sheet(1991, a, GrowthMode::Weighted).unwrap();
        let r = uniform::run_sheet(&m, cfg.protocol.input, Backend::Cpu, &[399]).unwrap();
        let out = &r.samples[0].1;
        let sim = mean(out);
        let u = st.uniform(a);
        assert!(u.settled && u.lambda_max < 1.0, "{u:?}");
        assert!(
            uniform::contrast(out) < 1e-4,
            "a uniform sheet patterned at {a}"
        );
        assert!(
            (sim - u.output).abs() < 1e-4,
            "a {a}: sheet {sim}, predicted {}",
            u.output
        );
        // A wrong calibration predicts a different state.
        let wrong = st.uniform(1.2 * a).output;
        assert!(
            (sim - wrong).abs() > 1e-3,
            "the check cannot tell {a} from {}",
            1.2 * a
        );
    }
}

#[test]
fn the_onset_separates_uniform_from_patterned_runs() {
    // Noise seeds the pattern; below the prediction it dies out, above it
    // grows. Checked on a seed and a sheet size the protocol was not set on.
    let mut cfg = Config::builtin();
    for area in 0..2 {
        cfg.model["areas"][area]["size"] = serde_json::json!([48, 40]);
    }
    let (_, onset) = uniform::predict(&cfg, 7).unwrap();
    let o = onset.unwrap();
    let contrast_at = |a: f64| {
        let m = cfg.sheet(7, a, GrowthMode::Weighted).unwrap();
        let r = uniform::run_sheet(&m, cfg.protocol.input, Backend::Cpu, &[799]).unwrap();
        uniform::contrast(&r.samples[0].1)
    };
    let limit = cfg.protocol.pattern_contrast;
    assert!(contrast_at(0.9 * o.a) < limit);
    assert!(contrast_at(1.1 * o.a) > limit);
    // The hexagonal spacing mark tells a hexagonal lattice (4 pi / (sqrt 3
    // k)) from a square one of the same wave number (2 pi / k): 15 % apart.
    let (hex, square) = (
        hexagonal_spacing(o.k_star),
        2.0 * std::f64::consts::PI / o.k_star,
    );
    assert!((square / hex - 1.0).abs() > 0.05);
}

// ---- the lattice measures on inputs with known answers -------------------

#[test]
fn torus_regions_join_across_the_edge() {
    // A bubble split by the left/right edge is one region centred on it.
    let (w, h) = (10, 4);
    let mut v = vec![0.0f32; w * h];
    for y in 1..3 {
        v[y * w] = 1.0;
        v[y * w + w - 1] = 1.0;
    }
    assert_eq!(regions_above(&v, w, h, 0.5).len(), 2);
    let r = torus_regions(&v, w, h, 0.5);
    assert_eq!(r.len(), 1);
    let cx = r[0].centroid[0];
    assert!((ring_offset(cx, 9.5, 10.0)).abs() < 1e-9, "{cx}");
}

/// A lattice of `n x m` points that tiles a `w x h` torus: rows
/// `h / m` apart, every other row shifted by half a spacing when `hex`.
fn lattice(n: usize, m: usize, w: usize, h: usize, hex: bool) -> Vec<[f64; 2]> {
    let (a, dy) = (w as f64 / n as f64, h as f64 / m as f64);
    let mut p = Vec::new();
    for j in 0..m {
        for i in 0..n {
            let shift = if hex && j % 2 == 1 { 0.5 * a } else { 0.0 };
            p.push([i as f64 * a + shift, j as f64 * dy]);
        }
    }
    p
}

#[test]
fn psi6_tells_a_triangular_lattice_from_a_square_one() {
    // Spacing 10, rows 69 / 8 = 8.625 apart (ideal 8.66).
    let hex = psi6(&lattice(6, 8, 60, 69, true), 60, 69).unwrap();
    assert!(hex > 0.95, "{hex}");
    let sq = lattice(6, 6, 60, 60, false);
    let s = psi6(&sq, 60, 60).unwrap();
    assert!(s < 0.5, "a square lattice passes as hexagonal: {s}");
    let sp = torus_spacing(&sq, 60, 60).unwrap();
    assert!((sp.mean - 10.0).abs() < 1e-9 && sp.cv < 1e-9);
    assert_eq!(psi6(&sq[..6], 60, 60), None);
}

#[test]
fn displacement_on_a_torus_wraps() {
    let a = [[0.5, 3.0], [5.0, 5.0]];
    let b = [[9.7, 3.0], [5.0, 5.4]];
    let (d, f) = torus_displacement(&a, &b, 10, 10, 2.0).unwrap();
    assert!((d - 0.6).abs() < 1e-9 && f == 1.0, "{d} {f}");
    // A step past max_step is not a match.
    let (d, f) = torus_displacement(&a, &b, 10, 10, 0.5).unwrap();
    assert!((d - 0.4).abs() < 1e-9 && f == 0.5, "{d} {f}");
    assert_eq!(torus_displacement(&a, &b, 10, 10, 0.1), None);
}

// ---- the commensurate kernel and the Kohonen winner ----------------------

#[test]
fn the_fitting_lattice_is_the_least_strained_one() {
    // 64 / 14.08 = 4.5 columns do not fit; 7 columns of 9.14 and 8 rows of
    // 7.92 do, to 1 %.
    let (n, m, strain) = uniform::lattice_fit(64, 64, 14.08).unwrap();
    assert_eq!((n, m), (7, 8));
    assert!((strain + 0.0103).abs() < 1e-3, "{strain}");
    // 48x48: 5 columns of 9.6, 6 rows (+3.9 %).
    let (n, m, strain) = uniform::lattice_fit(48, 48, 14.08).unwrap();
    assert_eq!((n, m), (5, 6));
    assert!(strain > 0.03 && strain < 0.05, "{strain}");
    // Nothing fits a sheet narrower than 0.6 spacings.
    assert_eq!(uniform::lattice_fit(8, 8, 14.08), None);
}

#[test]
fn the_commensurate_kernel_predicts_the_fitting_spacing() {
    let cfg = Config::builtin();
    let (c, fit) = cfg.commensurate(1991).unwrap();
    assert_eq!((fit.columns, fit.rows), (7, 8));
    let (_, onset) = uniform::predict(&c, 1991).unwrap();
    let hex = uniform::hex_spacing(&onset.unwrap());
    assert!((hex / (64.0 / 7.0) - 1.0).abs() <= 1e-3, "{hex}");
    assert!((fit.predicted - hex).abs() < 1e-9);
    // The shipped kernel's prediction is not commensurate: the check can
    // fail.
    let (_, o1) = uniform::predict(&cfg, 1991).unwrap();
    let hex1 = uniform::hex_spacing(&o1.unwrap());
    assert!((hex1 / (64.0 / 7.0) - 1.0).abs() > 0.05, "{hex1}");
    assert!(fit.scale > 0.5 && fit.scale < 0.8, "{}", fit.scale);
}

#[test]
fn the_torus_lattices_are_triads_of_the_sheet_ranked_by_growth() {
    let cfg = Config::builtin();
    let (st, onset) = uniform::predict(&cfg, 1991).unwrap();
    let onset = onset.unwrap().a;
    let a = cfg.protocol.lattice_factor * onset;
    let u = st.uniform(a);
    let lattices = st.torus_lattices(&u, 5);
    assert_eq!(lattices.len(), 5);
    // The fastest on 64x64 at the asset's factor: 23 spots 13.91 apart,
    // then 24 at 13.60 (the triads docs/experiments.md works by hand at
    // 1.05 x the onset; the ranking is the same at 1.02 x).
    assert_eq!((lattices[0].bubbles, lattices[1].bubbles), (23, 24));
    assert!((lattices[0].spacing - 13.913).abs() < 1e-3);
    assert!((lattices[1].spacing - 13.597).abs() < 1e-3);
    for (i, l) in lattices.iter().enumerate() {
        // Three modes summing to zero on the sheet, each growing as stated.
        for c in 0..2 {
            let sum: i64 = l.modes.iter().map(|k| k[c]).sum();
            assert_eq!(sum.rem_euclid(64), 0, "{l:?}");
        }
        let mean = l.growth.iter().sum::<f64>() / 3.0;
        assert!((mean - l.mean_growth).abs() < 1e-12);
        // Slower growing lattices come later, and none twice.
        if i > 0 {
            assert!(lattices[i - 1].mean_growth >= l.mean_growth);
            assert!(lattices[..i].iter().all(|p| p.bubbles != l.bubbles
                || (p.spacing - l.spacing).abs() > 1e-6
                || (p.mean_growth - l.mean_growth).abs() > 1e-9));
        }
    }
    // Its modes grow fastest near the sheet's most unstable one: the
    // largest lambda of the fastest lattice is the sheet's lambda_max.
    let top = lattices[0].growth.iter().cloned().fold(f64::MIN, f64::max);
    assert!((top - u.lambda_max).abs() < 1e-12, "{top} {}", u.lambda_max);
    // Below the onset every lattice decays: the ranking still holds, the
    // growth says so.
    let below = st.torus_lattices(&st.uniform(0.9 * onset), 1);
    assert!(below[0].mean_growth < 1.0);
}

/// A 32x32 sheet at `rest` with one Gaussian bubble of peak 0.9.
fn one_bubble(rest: f32) -> Vec<f32> {
    (0..32 * 32)
        .map(|i| {
            let (x, y) = ((i % 32) as f32 - 16.0, (i / 32) as f32 - 16.0);
            rest + (0.9 - rest) * (-(x * x + y * y) / (2.0 * 2.5 * 2.5)).exp()
        })
        .collect()
}

#[test]
fn a_clean_winner_has_a_silent_rest() {
    let w = uniform::winner_of(&one_bubble(0.047), 32, 32, 0.25);
    assert_eq!(w.bubbles, 1);
    assert!(w.contrast > 0.9, "{w:?}");
    assert!(w.size > 10 && w.size < 80, "{w:?}");
    // The same bubble over a half-active sheet does not pass.
    let w = uniform::winner_of(&one_bubble(0.35), 32, 32, 0.25);
    assert!(w.contrast < 0.9, "{w:?}");
    // A flat sheet has no winner.
    let w = uniform::winner_of(&[0.5; 32 * 32], 32, 32, 0.25);
    assert_eq!((w.bubbles, w.size, w.contrast), (0, 0, 0.0));
}

#[test]
fn a_sheet_wide_region_is_no_winner() {
    // Everything above half the maximum: one region, nothing to contrast.
    let v: Vec<f32> = (0..32 * 32)
        .map(|i| 0.6 + 0.4 * ((i % 7) as f32 / 7.0))
        .collect();
    let w = uniform::winner_of(&v, 32, 32, 0.25);
    assert_eq!((w.bubbles, w.size), (1, 32 * 32));
    assert_eq!(w.contrast, 0.0);
}

/// The gross-link `name` of the Kohonen-style network, by name so that a
/// reordered asset cannot edit the wrong one.
fn kohonen_link<'a>(cfg: &'a mut Config, name: &str) -> &'a mut serde_json::Value {
    cfg.kohonen["links"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|l| l["name"] == name)
        .unwrap_or_else(|| panic!("the Kohonen network has no link {name}"))
}

/// The Kohonen-style network of the asset (Search 5 in
/// docs/experiments.md) after 800 cycles on seed 7, which the search did
/// not choose on: the uniform input leaves one clean winner. The same
/// network with its neighbourhood's presynaptic threshold at 0 (losers
/// excite each other again) keeps one winner but not a silent rest, and
/// with inhibition sampled at 5 % instead of from every node it breaks
/// into many bubbles: the contrast mark and the count can each fail.
#[test]
fn the_kohonen_network_leaves_one_clean_winner_and_needs_both_changes() {
    let mut cfg = Config::builtin();
    cfg.protocol.lattice_cycles = 800;
    let (w, _) = uniform::kohonen(&cfg, 7, Backend::Cpu).unwrap();
    assert_eq!(w.bubbles, 1, "{w:?}");
    assert!(w.contrast >= 0.9, "{w:?}");

    let mut leaky = cfg.clone();
    kohonen_link(&mut leaky, "neighbourhood")["classes"][0]["threshold"] = serde_json::json!(0.0);
    let (w, _) = uniform::kohonen(&leaky, 7, Backend::Cpu).unwrap();
    assert_eq!(w.bubbles, 1, "no neighbourhood threshold: {w:?}");
    assert!(w.contrast < 0.9, "no neighbourhood threshold: {w:?}");

    let mut sampled = cfg.clone();
    let competition = kohonen_link(&mut sampled, "competition");
    competition["growth"] = serde_json::json!("probabilistic");
    competition["connectivity"]["probability"] = serde_json::json!(0.05);
    let (w, _) = uniform::kohonen(&sampled, 7, Backend::Cpu).unwrap();
    assert!(w.bubbles > 1, "inhibition sampled at 5 %: {w:?}");
}

#[test]
fn density_spacing_recovers_a_perfect_lattices_spacing() {
    use nsp::experiments::bubbles::stability::density_spacing;
    // A 7 x 8 triangular lattice of spacing 9 fills 7 * 9 by 8 * 9 sqrt(3) / 2.
    let area = (7.0 * 9.0) * (8.0 * 9.0 * 3f64.sqrt() / 2.0);
    let d = density_spacing(56, area).unwrap();
    assert!((d - 9.0).abs() < 1e-9, "{d}");
    // One spot too many is a shorter spacing; none is no spacing.
    assert!(density_spacing(57, area).unwrap() < 8.95);
    assert_eq!(density_spacing(0, area), None);
}

#[test]
fn a_protocol_without_lattice_cycles_is_refused() {
    let mut cfg = Config::builtin();
    cfg.protocol.lattice_cycles = 0;
    let Err(e) = uniform::kohonen(&cfg, 1, Backend::Cpu) else {
        panic!("a protocol of 0 lattice cycles ran");
    };
    assert!(e.to_string().contains("lattice_cycles"), "{e}");
}
