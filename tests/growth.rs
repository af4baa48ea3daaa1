//! Growth (equations.md section 7 and section 2's scale factors): statistical
//! and exact checks of every connectivity function, border, growth mode and
//! calibration mode.

use nsp::csr::Csr;
use nsp::growth::{grow, GrowthError};
use nsp::model::Model;
use nsp::network::{ClassNet, Network};

// ---------------------------------------------------------------- helpers

/// A model with an input area `a`, a cortical area `b` and more areas, and
/// the given links (JSON array items).
fn model_json(a: [u32; 2], b: [u32; 2], extra_areas: &str, links: &str) -> String {
    format!(
        r#"{{"seed": 7, "areas": [
            {{"name": "a", "size": [{}, {}], "kind": "input"}},
            {{"name": "b", "size": [{}, {}], "kind": "cortical"}}{extra_areas}
        ], "links": [{links}]}}"#,
        a[0], a[1], b[0], b[1]
    )
}

fn net_of(json: &str) -> Network {
    let m = Model::from_json(json).unwrap_or_else(|e| panic!("model: {e}\n{json}"));
    let n = grow(&m).expect("growth");
    for c in &n.classes {
        check_csr(c);
    }
    n
}

/// One gross-link from `from` to `to` between `a` (size `a`) and `b`.
fn one_link(a: [u32; 2], b: [u32; 2], link: &str) -> Network {
    net_of(&model_json(a, b, "", link))
}

/// CSR invariants every class must hold.
fn check_csr(c: &ClassNet) {
    let m = &c.csr;
    assert_eq!(m.row_ptr.len(), m.rows + 1, "{}", c.name);
    assert_eq!(m.row_ptr[0], 0);
    assert_eq!(*m.row_ptr.last().unwrap() as usize, m.nnz());
    assert_eq!(m.weights.len(), m.col_idx.len());
    for i in 0..m.rows {
        assert!(m.row_ptr[i] <= m.row_ptr[i + 1]);
        let r = &m.col_idx[m.row(i)];
        assert!(
            r.windows(2).all(|w| w[0] <= w[1]),
            "{}: row {i} not sorted: {r:?}",
            c.name
        );
        assert!(
            r.iter().all(|&j| (j as usize) < m.cols),
            "{}: row {i} column out of range",
            c.name
        );
    }
    assert!(
        m.weights.iter().all(|w| (0.0..=1.0).contains(w)),
        "{}: weight outside [0,1]",
        c.name
    );
    assert!(c.scale.is_finite());
}

fn class<'a>(n: &'a Network, name: &str) -> &'a Csr {
    &n.classes
        .iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no class {name}"))
        .csr
}

fn row(m: &Csr, i: usize) -> &[u32] {
    &m.col_idx[m.row(i)]
}

fn weights(m: &Csr, i: usize) -> &[f32] {
    &m.weights[m.row(i)]
}

/// `|count - n p| <= 5 sd + 0.5` for a binomial(n, p) count.
fn assert_binomial(what: &str, count: f64, n: f64, p: f64) {
    let sd = (n * p * (1.0 - p)).sqrt();
    assert!(
        (count - n * p).abs() <= 5.0 * sd + 0.5,
        "{what}: {count} links of {n} candidates, expected {} +- {}",
        n * p,
        5.0 * sd
    );
}

/// Per-offset link counts of a same-size, clip-border link over the sink
/// nodes at least `margin` from every edge: `(dx, dy) -> count`.
fn offset_counts(
    m: &Csr,
    w: usize,
    h: usize,
    margin: usize,
) -> (std::collections::BTreeMap<(i64, i64), usize>, usize) {
    let mut counts = std::collections::BTreeMap::new();
    let mut rows = 0;
    for y in margin..h - margin {
        for x in margin..w - margin {
            rows += 1;
            for &j in row(m, y * w + x) {
                let (sx, sy) = ((j as usize % w) as i64, (j as usize / w) as i64);
                *counts.entry((sx - x as i64, sy - y as i64)).or_insert(0) += 1;
            }
        }
    }
    (counts, rows)
}

fn offsets_within(range: f64) -> Vec<(i64, i64)> {
    let r = range.ceil() as i64;
    let mut v = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= range * range {
                v.push((dx, dy));
            }
        }
    }
    v
}

fn d_of((dx, dy): (i64, i64)) -> f64 {
    ((dx * dx + dy * dy) as f64).sqrt()
}

fn same_network(a: &Network, b: &Network) -> bool {
    a.classes.len() == b.classes.len()
        && a.classes.iter().zip(&b.classes).all(|(x, y)| {
            x.name == y.name && x.csr == y.csr && x.scale.to_bits() == y.scale.to_bits()
        })
}

// ------------------------------------------------ connectivity functions

#[test]
fn gaussian_link_frequency_follows_p_of_d() {
    let (w, range, sigma, peak) = (60usize, 5.0, 2.0, 0.8);
    let n = one_link(
        [60, 60],
        [60, 60],
        &format!(
            r#"{{"name": "g", "from": "a", "to": "b", "border": "clip",
               "connectivity": {{"type": "gaussian", "range": {range}, "sigma": {sigma}, "peak": {peak}}},
               "classes": [{{"name": "exc"}}]}}"#
        ),
    );
    assert_eq!(n.classes.len(), 1);
    assert_eq!(n.classes[0].name, "g.exc");
    assert_eq!((n.classes[0].from, n.classes[0].to), (0, 1));
    let m = class(&n, "g.exc");
    assert_eq!((m.rows, m.cols), (w * w, w * w));
    let (counts, rows) = offset_counts(m, w, w, 5);
    // Nothing beyond the range, anywhere.
    assert!(
        counts.keys().all(|&o| d_of(o) <= range),
        "link beyond range"
    );
    // Bin the candidates by squared distance.
    let mut bins: std::collections::BTreeMap<i64, (f64, f64)> = Default::default();
    for o in offsets_within(range) {
        let e = bins.entry(o.0 * o.0 + o.1 * o.1).or_default();
        e.0 += *counts.get(&o).unwrap_or(&0) as f64;
        e.1 += rows as f64;
    }
    assert!(bins.len() > 12);
    for (d2, (count, cands)) in bins {
        let p = peak * (-(d2 as f64) / (2.0 * sigma * sigma)).exp();
        assert_binomial(&format!("d^2 = {d2}"), count, cands, p);
    }
}

#[test]
fn mexican_hat_splits_signs_at_the_zero_crossing() {
    let (w, range, se, si) = (48usize, 6.0f64, 1.5f64, 3.0f64);
    let n = net_of(&model_json(
        [4, 4],
        [48, 48],
        "",
        &format!(
            r#"{{"name": "li", "from": "b", "to": "b", "border": "clip",
               "connectivity": {{"type": "lateral_inhibition", "range": {range}, "sigma_e": {se}, "sigma_i": {si}, "peak": 1.0}},
               "classes": [{{"name": "exc", "weight": {{"constant": 0.9}}}},
                           {{"name": "inh", "sign": "inhibitory", "weight": {{"constant": 0.3}}}}]}}"#
        ),
    ));
    assert_eq!(
        n.classes
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>(),
        ["li.exc", "li.inh"]
    );
    let q = (se / si).powi(2);
    let p = |d: f64| {
        let e = |s: f64| (-d * d / (2.0 * s * s)).exp();
        (e(se) - q * e(si)) / (1.0 - q)
    };
    let d0 = (2.0 * q.ln() * se * se * si * si / (se * se - si * si)).sqrt();
    assert!(p(d0).abs() < 1e-12 && p(d0 - 0.1) > 0.0 && p(d0 + 0.1) < 0.0);
    for (name, exc, wt) in [("li.exc", true, 0.9f32), ("li.inh", false, 0.3)] {
        let m = class(&n, name);
        assert!(m.weights.iter().all(|&x| x == wt));
        let (counts, rows) = offset_counts(m, w, w, 6);
        let mut expect = 0.0;
        let mut var = 0.0;
        for o in offsets_within(range) {
            let pd = p(d_of(o));
            if o == (0, 0) || (pd > 0.0) != exc || pd == 0.0 {
                continue;
            }
            expect += pd.abs() * rows as f64;
            var += pd.abs() * (1.0 - pd.abs()) * rows as f64;
        }
        let mut total = 0.0;
        for (&o, &c) in &counts {
            let d = d_of(o);
            assert!(o != (0, 0), "{name}: self link");
            assert!(d <= range);
            if exc {
                assert!(
                    d < d0,
                    "{name}: excitatory link at d = {d} beyond the zero crossing {d0}"
                );
            } else {
                assert!(
                    d > d0,
                    "{name}: inhibitory link at d = {d} inside the zero crossing {d0}"
                );
            }
            total += c as f64;
        }
        assert!(
            (total - expect).abs() <= 5.0 * var.sqrt() + 0.5,
            "{name}: {total} links, expected {expect} +- {}",
            5.0 * var.sqrt()
        );
    }
}

#[test]
fn rings_have_their_probabilities_and_signs() {
    let w = 40usize;
    let n = net_of(&model_json(
        [4, 4],
        [40, 40],
        "",
        r#"{"name": "r", "from": "b", "to": "b", "border": "clip", "self_links": true,
            "connectivity": {"type": "lateral_inhibition_rings", "range": 4.0,
                             "radii": [0.25, 0.5, 1.0], "probabilities": [1.0, 0.5, -0.6]},
            "classes": [{"name": "exc"}, {"name": "inh", "sign": "inhibitory"}]}"#,
    ));
    let (exc, rows) = offset_counts(class(&n, "r.exc"), w, w, 4);
    let (inh, _) = offset_counts(class(&n, "r.inh"), w, w, 4);
    let get =
        |m: &std::collections::BTreeMap<(i64, i64), usize>, o| *m.get(&o).unwrap_or(&0) as f64;
    let (mut ring1, mut n1, mut ring2, mut n2) = (0.0, 0.0, 0.0, 0.0);
    for o in offsets_within(4.0) {
        let d = d_of(o);
        if d <= 1.0 {
            // Ring 0, p = 1 (d = 0 included, self links allowed).
            assert_eq!(get(&exc, o), rows as f64, "ring 0 offset {o:?}");
            assert_eq!(get(&inh, o), 0.0);
        } else if d <= 2.0 {
            assert_eq!(get(&inh, o), 0.0, "ring 1 offset {o:?} is excitatory");
            ring1 += get(&exc, o);
            n1 += rows as f64;
        } else {
            assert_eq!(get(&exc, o), 0.0, "ring 2 offset {o:?} is inhibitory");
            ring2 += get(&inh, o);
            n2 += rows as f64;
        }
    }
    // (0, 2) lies exactly on the ring-1 boundary d = 0.5 * range.
    assert!(get(&exc, (0, 2)) > 0.0);
    assert_binomial("ring 1", ring1, n1, 0.5);
    assert_binomial("ring 2", ring2, n2, 0.6);
    assert!(exc.keys().chain(inh.keys()).all(|&o| d_of(o) <= 4.0));
}

// ------------------------------------------------------------- borders

/// Links of a 5x5 -> 5x5 link growing every candidate within 1.5.
fn every_candidate(border: &str, a: [u32; 2], range: f64) -> Network {
    one_link(
        a,
        a,
        &format!(
            r#"{{"name": "k", "from": "a", "to": "b", "border": "{border}",
               "connectivity": {{"type": "lateral_inhibition_rings", "range": {range}, "radii": [1.0], "probabilities": [1.0]}},
               "classes": [{{"name": "exc"}}]}}"#
        ),
    )
}

#[test]
fn borders_at_the_corners() {
    let mirror = every_candidate("mirror", [5, 5], 1.5);
    let wrap = every_candidate("wrap", [5, 5], 1.5);
    let clip = every_candidate("clip", [5, 5], 1.5);
    let (m, w, c) = (
        class(&mirror, "k.exc"),
        class(&wrap, "k.exc"),
        class(&clip, "k.exc"),
    );
    // Corner (0, 0): -1 mirrors to 1 (duplicates kept), wraps to 4.
    assert_eq!(row(m, 0), [0, 1, 1, 5, 5, 6, 6, 6, 6]);
    assert_eq!(row(w, 0), [0, 1, 4, 5, 6, 9, 20, 21, 24]);
    assert_eq!(row(c, 0), [0, 1, 5, 6]);
    // Corner (4, 4): 5 mirrors to 3, wraps to 0.
    assert_eq!(row(m, 24), [18, 18, 18, 18, 19, 19, 23, 23, 24]);
    assert_eq!(row(w, 24), [0, 3, 4, 15, 18, 19, 20, 23, 24]);
    assert_eq!(row(c, 24), [18, 19, 23, 24]);
    // Edge (2, 0).
    assert_eq!(row(m, 2), [1, 2, 3, 6, 6, 7, 7, 8, 8]);
    // An interior node is the same under every border.
    assert_eq!(row(m, 12), [6, 7, 8, 11, 12, 13, 16, 17, 18]);
    assert_eq!(row(m, 12), row(w, 12));
    assert_eq!(row(m, 12), row(c, 12));
    assert_eq!(m.nnz(), 25 * 9);
    assert_eq!(w.nnz(), 25 * 9);
    assert_eq!(c.nnz(), 9 * 9 + 12 * 6 + 4 * 4);
}

#[test]
fn mirror_and_wrap_far_outside_a_narrow_sheet() {
    // A 3x1 sheet with range 4: candidates reflect several times, and the
    // height of 1 maps every y to 0.
    let bounce = |mut p: i64, w: i64| {
        while p < 0 || p >= w {
            if p < 0 {
                p = -p;
            }
            if p >= w {
                p = 2 * (w - 1) - p;
            }
        }
        p as u32
    };
    let mirror = every_candidate("mirror", [3, 1], 4.0);
    let wrap = every_candidate("wrap", [3, 1], 4.0);
    for x in 0..3i64 {
        let mut em = Vec::new();
        let mut ew = Vec::new();
        for (dx, _) in offsets_within(4.0) {
            em.push(bounce(x + dx, 3));
            ew.push((x + dx).rem_euclid(3) as u32);
        }
        em.sort();
        ew.sort();
        assert_eq!(
            row(class(&mirror, "k.exc"), x as usize),
            em.as_slice(),
            "mirror x = {x}"
        );
        assert_eq!(
            row(class(&wrap, "k.exc"), x as usize),
            ew.as_slice(),
            "wrap x = {x}"
        );
    }
}

// ------------------------------------------------- different-size areas

#[test]
fn different_sizes_map_centres() {
    // 4x4 -> 8x8 and 8x8 -> 4x4, weighted, so every candidate shows up with
    // weight init * p(d), d measured from xs = (x + 0.5) Ws / Wk - 0.5.
    let link = |from: &str, to: &str| {
        format!(
            r#"{{"name": "{from}{to}", "from": "{from}", "to": "{to}", "border": "clip", "growth": "weighted",
               "connectivity": {{"type": "gaussian", "range": 1.0, "sigma": 0.5}},
               "classes": [{{"name": "exc", "weight": {{"constant": 0.5}}}}]}}"#
        )
    };
    let json = model_json(
        [4, 4],
        [8, 8],
        r#", {"name": "c", "size": [4, 4], "kind": "cortical"}"#,
        &format!("{}, {}", link("a", "b"), link("b", "c")),
    );
    let n = net_of(&json);
    for (name, ws, wk) in [("ab.exc", 4usize, 8usize), ("bc.exc", 8, 4)] {
        let m = class(&n, name);
        assert_eq!((m.rows, m.cols), (wk * wk, ws * ws));
        for y in 0..wk {
            for x in 0..wk {
                let map = |c: usize| (c as f64 + 0.5) * ws as f64 / wk as f64 - 0.5;
                let (xs, ys) = (map(x), map(y));
                let mut expect = Vec::new();
                for sy in 0..ws {
                    for sx in 0..ws {
                        let d2 = (sx as f64 - xs).powi(2) + (sy as f64 - ys).powi(2);
                        if d2 <= 1.0 {
                            expect.push(((sy * ws + sx) as u32, 0.5 * (-d2 / 0.5).exp()));
                        }
                    }
                }
                let i = y * wk + x;
                let got: Vec<u32> = row(m, i).to_vec();
                let want: Vec<u32> = expect.iter().map(|e| e.0).collect();
                assert_eq!(got, want, "{name} sink ({x}, {y}) -> ({xs}, {ys})");
                for (g, e) in weights(m, i).iter().zip(&expect) {
                    assert!(
                        (*g as f64 - e.1).abs() < 1e-6,
                        "{name} ({x},{y}): weight {g}, expected {}",
                        e.1
                    );
                }
                if ws < wk {
                    // The strongest source is the one under the sink centre.
                    let best = row(m, i)[weights(m, i)
                        .iter()
                        .enumerate()
                        .max_by(|a, b| a.1.total_cmp(b.1))
                        .unwrap()
                        .0];
                    assert_eq!(best as usize, (y / 2) * ws + x / 2, "{name} ({x}, {y})");
                }
            }
        }
    }
}

// ------------------------------------------- sign-neutral functions

#[test]
fn one_to_one_links_node_i_to_node_i() {
    let link = |p: f64, from: &str, self_links: bool| {
        format!(
            r#"{{"name": "o{}", "from": "{from}", "to": "b", "self_links": {self_links},
               "connectivity": {{"type": "one_to_one", "probability": {p}}},
               "classes": [{{"name": "exc"}}]}}"#,
            (p * 10.0) as u32
        )
    };
    let n = net_of(&model_json(
        [100, 70],
        [100, 70],
        "",
        &format!("{}, {}", link(1.0, "a", false), link(0.3, "a", false)),
    ));
    let all = class(&n, "o10.exc");
    let some = class(&n, "o3.exc");
    for i in 0..7000 {
        assert_eq!(row(all, i), [i as u32]);
        assert!(row(some, i).iter().all(|&j| j == i as u32));
    }
    assert_binomial("one_to_one p = 0.3", some.nnz() as f64, 7000.0, 0.3);
    // A self gross-link: node i to itself is a self link.
    let n = net_of(&model_json(
        [3, 3],
        [10, 7],
        "",
        &format!("{}, {}", link(1.0, "b", false), link(0.5, "b", true)),
    ));
    assert_eq!(class(&n, "o10.exc").nnz(), 0);
    assert!(class(&n, "o5.exc").nnz() > 0);
}

#[test]
fn full_links_every_pair() {
    let link = |name: &str, p: f64, from: &str| {
        format!(
            r#"{{"name": "{name}", "from": "{from}", "to": "b",
               "connectivity": {{"type": "full", "probability": {p}}},
               "classes": [{{"name": "exc"}}]}}"#
        )
    };
    let n = net_of(&model_json(
        [30, 30],
        [20, 20],
        "",
        &format!(
            "{}, {}, {}",
            link("all", 1.0, "a"),
            link("some", 0.25, "a"),
            link("me", 1.0, "b")
        ),
    ));
    let all = class(&n, "all.exc");
    assert_eq!((all.rows, all.cols, all.nnz()), (400, 900, 400 * 900));
    for i in 0..400 {
        assert!(row(all, i).iter().copied().eq(0..900));
    }
    assert_binomial(
        "full p = 0.25",
        class(&n, "some.exc").nnz() as f64,
        400.0 * 900.0,
        0.25,
    );
    // Every column gets about its share.
    let mut per_col = vec![0usize; 900];
    for &j in class(&n, "some.exc").col_idx.iter() {
        per_col[j as usize] += 1;
    }
    assert!(per_col.iter().all(|&c| c > 50 && c < 150));
    let me = class(&n, "me.exc");
    assert_eq!(me.nnz(), 400 * 399);
    for i in 0..400 {
        assert!(!row(me, i).contains(&(i as u32)));
    }
}

#[test]
fn segmented_partitions_both_directions() {
    let json = r#"{"areas": [
        {"name": "motor", "size": [16, 16], "kind": "cortical"},
        {"name": "sender", "size": [6, 1], "kind": "sender"},
        {"name": "osc", "size": [6, 1], "kind": "input"},
        {"name": "tall", "size": [7, 20], "kind": "input"},
        {"name": "sq", "size": [2, 2], "kind": "cortical"}],
      "links": [
        {"name": "down", "from": "motor", "to": "sender", "connectivity": {"type": "segmented", "axis": "x"},
         "classes": [{"name": "exc"}]},
        {"name": "up", "from": "osc", "to": "motor", "connectivity": {"type": "segmented", "axis": "x"},
         "classes": [{"name": "exc"}]},
        {"name": "ydown", "from": "tall", "to": "sq", "connectivity": {"type": "segmented", "axis": "y"},
         "classes": [{"name": "exc"}]},
        {"name": "half", "from": "motor", "to": "sender", "connectivity": {"type": "segmented", "probability": 0.5},
         "classes": [{"name": "exc"}]}]}"#;
    let n = net_of(json);
    // motor (16x16) -> sender (6 nodes): sink m gets the motor nodes with
    // floor(x * 6 / 16) = m, each motor node in exactly one stripe.
    let down = class(&n, "down.exc");
    let mut seen = vec![0; 256];
    for m in 0..6 {
        let want: Vec<u32> = (0..256u32)
            .filter(|&j| (j % 16) as usize * 6 / 16 == m)
            .collect();
        assert_eq!(row(down, m), want.as_slice(), "stripe {m}");
        for &j in row(down, m) {
            seen[j as usize] += 1;
        }
    }
    assert!(seen.iter().all(|&s| s == 1));
    let sizes: Vec<usize> = (0..6).map(|m| row(down, m).len() / 16).collect();
    assert_eq!(sizes, [3, 3, 2, 3, 3, 2]);
    // osc (6) -> motor (16x16): motor node (x, y) gets osc node floor(x * 6 / 16).
    let up = class(&n, "up.exc");
    for i in 0..256 {
        assert_eq!(row(up, i), [((i % 16) * 6 / 16) as u32]);
    }
    // Along y: tall (7x20) -> 2x2: sink m gets rows y with floor(y * 4 / 20) = m.
    let yd = class(&n, "ydown.exc");
    for m in 0..4 {
        let want: Vec<u32> = (0..140u32)
            .filter(|&j| (j / 7) as usize * 4 / 20 == m)
            .collect();
        assert_eq!(row(yd, m), want.as_slice());
        assert_eq!(want.len(), 35);
    }
    let half = class(&n, "half.exc");
    assert!(half.col_idx.iter().all(|&j| down.col_idx.contains(&j)));
    for m in 0..6 {
        assert!(row(half, m).iter().all(|j| row(down, m).contains(j)));
    }
    assert_binomial("segmented p = 0.5", half.nnz() as f64, 256.0, 0.5);
}

// ----------------------------------------------------------- self links

#[test]
fn no_self_links_unless_asked() {
    let link = |name: &str, size_area: &str, self_links: bool| {
        format!(
            r#"{{"name": "{name}", "from": "{size_area}", "to": "{size_area}", "border": "mirror", "growth": "weighted",
               "self_links": {self_links},
               "connectivity": {{"type": "gaussian", "range": 2.0, "sigma": 1.0}},
               "classes": [{{"name": "exc"}}]}}"#
        )
    };
    let n = net_of(&model_json(
        [3, 3],
        [10, 10],
        r#", {"name": "thin", "size": [1, 5], "kind": "cortical"}"#,
        &[
            link("no", "b", false),
            link("yes", "b", true),
            link("thin_no", "thin", false),
            link("thin_yes", "thin", true),
        ]
        .join(","),
    ));
    let (no, yes) = (class(&n, "no.exc"), class(&n, "yes.exc"));
    for i in 0..100 {
        assert_eq!(row(no, i).iter().filter(|&&j| j == i as u32).count(), 0);
        // d = 0 always, and near the edge mirror images of the node itself
        // (node 1's candidate at x = -1 is node 1 again).
        let own = row(yes, i).iter().filter(|&&j| j == i as u32).count();
        let (x, y) = (i % 10, i / 10);
        let images = |c: usize| if c == 1 || c == 8 { 2 } else { 1 };
        let expect = match (images(x), images(y)) {
            (2, 2) => 3, // (0,0), (-2,0), (0,-2); (-2,-2) is beyond range 2
            (a, b) => a * b,
        };
        assert_eq!(own, expect, "row {i}: {:?}", row(yes, i));
        let rest: Vec<u32> = row(yes, i)
            .iter()
            .copied()
            .filter(|&j| j != i as u32)
            .collect();
        assert_eq!(rest, row(no, i));
    }
    // On a sheet 1 wide, mirroring maps every x to 0: candidates beside a
    // node become the node itself and are dropped too.
    let (tn, ty) = (class(&n, "thin_no.exc"), class(&n, "thin_yes.exc"));
    for i in 0..5 {
        assert!(!row(tn, i).contains(&(i as u32)));
        assert!(row(ty, i).iter().filter(|&&j| j == i as u32).count() >= 3);
    }
}

// -------------------------------------------------------- determinism

fn neurobot(seed: Option<u64>) -> Model {
    let mut m = Model::load(None).unwrap();
    if let Some(s) = seed {
        m.seed = s;
    }
    m
}

#[test]
fn growth_is_deterministic_and_seeded() {
    let m = neurobot(None);
    let a = grow(&m).unwrap();
    let b = grow(&m).unwrap();
    assert!(same_network(&a, &b));
    assert_eq!(a.seed, m.seed);
    assert_eq!(a.areas.len(), m.areas.len());
    let names: Vec<String> = m
        .links
        .iter()
        .flat_map(|l| {
            l.classes
                .iter()
                .map(move |c| format!("{}.{}", l.name, c.name))
        })
        .collect();
    assert_eq!(
        a.classes.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        names
    );
    // Thread count does not matter.
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let c = pool.install(|| grow(&m).unwrap());
        assert!(same_network(&a, &c), "{threads} threads");
    }
    // Another seed grows other links.
    let d = grow(&neurobot(Some(m.seed + 1))).unwrap();
    assert!(!same_network(&a, &d));
    let r2vc = |n: &Network| n.classes[0].csr.clone();
    assert_ne!(r2vc(&a), r2vc(&d));
    // A link's links depend on the seed and its own index only.
    let mut e = m.clone();
    if let nsp::model::Connectivity::LateralInhibition { peak, .. } = &mut e.links[1].connectivity {
        *peak = 0.5;
    } else {
        panic!("links[1] of neurobot2 is lateral inhibition");
    }
    let e = grow(&e).unwrap();
    assert_eq!(r2vc(&a), r2vc(&e));
    assert_ne!(a.classes[1].csr, e.classes[1].csr);
    for (x, y) in a.classes.iter().zip(&e.classes).skip(3) {
        assert_eq!(x.csr, y.csr, "{}", x.name);
    }
}

// ------------------------------------------------------- growth modes

#[test]
fn weighted_mode_scales_the_initial_weight_by_p() {
    let (w, range, se, si) = (30usize, 5.0f64, 1.2f64, 2.4f64);
    let n = net_of(&model_json(
        [4, 4],
        [30, 30],
        "",
        &format!(
            r#"{{"name": "li", "from": "b", "to": "b", "border": "clip", "growth": "weighted",
               "connectivity": {{"type": "lateral_inhibition", "range": {range}, "sigma_e": {se}, "sigma_i": {si}, "peak": 0.9}},
               "classes": [{{"name": "exc", "weight": {{"constant": 0.9}}}},
                           {{"name": "inh", "sign": "inhibitory", "weight": {{"uniform": [0.2, 0.4]}}}}]}}"#
        ),
    ));
    let q = (se / si).powi(2);
    let p = |d2: f64| {
        let e = |s: f64| (-d2 / (2.0 * s * s)).exp();
        0.9 * (e(se) - q * e(si)) / (1.0 - q)
    };
    let (exc, inh) = (class(&n, "li.exc"), class(&n, "li.inh"));
    let mut inh_rel = Vec::new();
    for y in 5..w - 5 {
        for x in 5..w - 5 {
            let i = y * w + x;
            for (m, positive) in [(exc, true), (inh, false)] {
                let mut want = Vec::new();
                for (dx, dy) in offsets_within(range) {
                    let pd = p((dx * dx + dy * dy) as f64);
                    if (dx, dy) != (0, 0) && pd != 0.0 && (pd > 0.0) == positive {
                        want.push((
                            ((y as i64 + dy) * w as i64 + x as i64 + dx) as u32,
                            pd.abs(),
                        ));
                    }
                }
                want.sort_by_key(|e| e.0);
                assert_eq!(
                    row(m, i),
                    want.iter().map(|e| e.0).collect::<Vec<_>>().as_slice()
                );
                for (&g, &(_, a)) in weights(m, i).iter().zip(&want) {
                    if positive {
                        assert!(
                            (g as f64 - 0.9 * a).abs() < 1e-6,
                            "exc weight {g} vs {}",
                            0.9 * a
                        );
                    } else {
                        let rel = g as f64 / a;
                        assert!(
                            (0.2 - 1e-6..=0.4 + 1e-6).contains(&rel),
                            "inh weight {g} for |p| {a}"
                        );
                        inh_rel.push(rel);
                    }
                }
            }
        }
    }
    // The uniform draws spread over [0.2, 0.4].
    let mean = inh_rel.iter().sum::<f64>() / inh_rel.len() as f64;
    assert!((mean - 0.3).abs() < 0.01, "mean {mean}");
    assert!(inh_rel.iter().any(|&r| r < 0.21) && inh_rel.iter().any(|&r| r > 0.39));
}

#[test]
fn uniform_initial_weights_in_probabilistic_mode() {
    let n = one_link(
        [40, 40],
        [40, 40],
        r#"{"name": "g", "from": "a", "to": "b",
            "connectivity": {"type": "gaussian", "range": 3.0, "sigma": 2.0},
            "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}}]}"#,
    );
    let wts = &class(&n, "g.exc").weights;
    assert!(wts.len() > 10_000);
    assert!(wts.iter().all(|&w| (0.3..=0.7).contains(&w)));
    let mean = wts.iter().map(|&w| w as f64).sum::<f64>() / wts.len() as f64;
    let sd = 0.4 / 12f64.sqrt() / (wts.len() as f64).sqrt();
    assert!((mean - 0.5).abs() < 5.0 * sd, "mean {mean}");
    let low = wts.iter().filter(|&&w| w < 0.4).count() as f64;
    assert_binomial("weights below 0.4", low, wts.len() as f64, 0.25);
}

// --------------------------------------------------------- calibration

/// `mean over rows of sum_j c_ij` of a class into an area of `nodes` nodes.
fn mean_fan_in(c: &ClassNet) -> f64 {
    c.csr.weights.iter().map(|&w| w as f64).sum::<f64>() / c.csr.rows as f64
}

#[test]
fn fan_in_calibration_and_manual_gains() {
    let json = model_json(
        [20, 20],
        [20, 20],
        r#",
        {"name": "c", "size": [10, 10], "kind": "cortical", "calibration": {"mode": "manual"}},
        {"name": "d", "size": [5, 5], "kind": "cortical"}"#,
        r#"{"name": "ab", "from": "a", "to": "b",
            "connectivity": {"type": "gaussian", "range": 3.0, "sigma": 2.0},
            "classes": [{"name": "exc", "priority": 0.7, "weight": {"uniform": [0.3, 0.7]}}]},
           {"name": "bb", "from": "b", "to": "b",
            "connectivity": {"type": "lateral_inhibition", "range": 4.0, "sigma_e": 1.2, "sigma_i": 2.4},
            "classes": [{"name": "exc", "priority": 0.5, "weight": {"constant": 0.9}},
                        {"name": "inh", "sign": "inhibitory", "priority": 0.4, "weight": {"constant": 0.3}}]},
           {"name": "ab2", "from": "a", "to": "b",
            "connectivity": {"type": "inhibitory_gaussian", "range": 2.0, "sigma": 1.0, "peak": 0.5},
            "classes": [{"name": "inh", "sign": "inhibitory", "priority": 1.3}]},
           {"name": "ac", "from": "a", "to": "c",
            "connectivity": {"type": "gaussian", "range": 3.0, "sigma": 2.0},
            "classes": [{"name": "exc", "priority": 0.3, "gain": 2.5}]},
           {"name": "ad", "from": "a", "to": "d",
            "connectivity": {"type": "full", "probability": 0.0},
            "classes": [{"name": "exc", "priority": 0.8}]},
           {"name": "ad2", "from": "a", "to": "d",
            "connectivity": {"type": "inhibitory_gaussian", "range": 2.0, "sigma": 1.0, "peak": 0.0},
            "classes": [{"name": "inh", "sign": "inhibitory"}]}"#,
    )
    .replace(
        r#""name": "b", "size": [20, 20], "kind": "cortical""#,
        r#""name": "b", "size": [20, 20], "kind": "cortical", "calibration": {"excitatory": 0.6, "inhibitory": 1.5}"#,
    );
    let n = net_of(&json);
    let b = n.area_index("b").unwrap();
    for (sign, target) in [
        (nsp::model::Sign::Excitatory, 0.6),
        (nsp::model::Sign::Inhibitory, 1.5),
    ] {
        let into: Vec<&ClassNet> = n
            .classes
            .iter()
            .filter(|c| c.to == b && c.sign == sign)
            .collect();
        assert_eq!(into.len(), 2);
        let f: f64 = into
            .iter()
            .map(|c| c.priority as f64 * mean_fan_in(c))
            .sum();
        assert!(f > 0.0);
        for c in &into {
            let g = c.scale as f64 / c.priority as f64;
            assert!(
                (g * f - target).abs() < 1e-5 * target,
                "{}: g F = {}, expected {target}",
                c.name,
                g * f
            );
        }
        // The scaled drive of all classes together hits the target.
        let drive: f64 = into.iter().map(|c| c.scale as f64 * mean_fan_in(c)).sum();
        assert!((drive - target).abs() < 1e-5, "{sign:?} drive {drive}");
    }
    let ac = n.classes.iter().find(|c| c.name == "ac.exc").unwrap();
    assert!(ac.csr.nnz() > 0);
    assert_eq!(ac.scale, 0.3f32 * 2.5f32);
    for name in ["ad.exc", "ad2.inh"] {
        let c = n.classes.iter().find(|c| c.name == name).unwrap();
        assert_eq!(c.csr.nnz(), 0);
        assert_eq!(c.scale, 0.0, "{name}: zero fan-in gives scale 0");
    }
}

// ------------------------------------------------------------- scale

#[test]
fn a_million_links() {
    let n = one_link(
        [32, 32],
        [32, 32],
        r#"{"name": "f", "from": "a", "to": "b",
            "connectivity": {"type": "full"},
            "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}}]}"#,
    );
    let m = class(&n, "f.exc");
    assert_eq!(m.nnz(), 1 << 20);
    assert_eq!(n.synapses(), 1 << 20);
    assert!(row(m, 1023).iter().copied().eq(0..1024));
    let n2 = one_link(
        [128, 128],
        [128, 128],
        r#"{"name": "g", "from": "a", "to": "b", "growth": "weighted",
            "connectivity": {"type": "gaussian", "range": 4.5, "sigma": 2.0},
            "classes": [{"name": "exc"}]}"#,
    );
    // Mirror border: every sink has all 69 candidates within 4.5.
    assert_eq!(offsets_within(4.5).len(), 69);
    assert_eq!(class(&n2, "g.exc").nnz(), 128 * 128 * 69);
}

#[test]
fn hopeless_growth_is_an_error_not_a_panic() {
    let json = model_json(
        [1000, 1000],
        [1000, 1000],
        "",
        r#"{"name": "g", "from": "a", "to": "b",
            "connectivity": {"type": "gaussian", "range": 1e6, "sigma": 2.0},
            "classes": [{"name": "exc"}]}"#,
    );
    let m = Model::from_json(&json).unwrap();
    match grow(&m) {
        Err(GrowthError::Invalid { path, .. }) => assert_eq!(path, "links[0].connectivity.range"),
        Ok(_) => panic!("grew 10^18 candidates"),
    }
}
