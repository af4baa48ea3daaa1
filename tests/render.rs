//! Pictures: density plots, environment frames, weight maps, the GIF and
//! plots. Every assertion looks at pixels that a wrong drawing would change.

mod common;

use common::cli::scratch;
use common::scene::{panels, scene};

use image::{AnimationDecoder, Rgba, RgbaImage};
use nsp::csr::Csr;
use nsp::draw::weights::{render_weights_file, write_weight_figures};
use nsp::draw::{heat_map, line_plot, save_png, write_gif};
use nsp::model::{Colormap, NodeShape, Sign};
use nsp::render::density::{density_layout, PAD, PANEL_BG};
use nsp::render::frame::{ARM_COLOUR, JOINT_COLOUR, WORLD_BG};
use nsp::render::raster::PxRect;
use nsp::render::weights::{matrix_layout, mesh_layout, Scheme};
use nsp::render::*;
use nsp::state::Stage;
use std::path::PathBuf;
use std::time::Instant;

fn rgb(p: &Rgba<u8>) -> [u8; 3] {
    [p.0[0], p.0[1], p.0[2]]
}

fn lum(p: &Rgba<u8>) -> u32 {
    p.0[0] as u32 + p.0[1] as u32 + p.0[2] as u32
}

fn style(shape: NodeShape, colormap: Colormap) -> DensityStyle {
    DensityStyle {
        shape,
        colormap,
        range: ValueRange::PerFrame,
        label: Some("Visual-Out".into()),
        cell: Some(12),
    }
}

#[test]
fn grey_high_values_are_darker() {
    let st = style(NodeShape::Square, Colormap::Grey);
    let img = density_plot(&[0.0, 0.5, 1.0], 3, 1, &st);
    let l = density_layout(3, 1, &st);
    let px = |x| {
        let (cx, cy) = l.cell_centre(x, 0);
        *img.get_pixel(cx, cy)
    };
    assert!(lum(&px(2)) < lum(&px(1)), "high darker than middle");
    assert!(lum(&px(1)) < lum(&px(0)), "middle darker than low");
    assert_eq!(rgb(&px(0)), [255, 255, 255], "lowest white");
    assert_eq!(rgb(&px(2)), [0, 0, 0], "highest black");
    // A fixed range clamps: 1.0 in [0, 10] is nearly white.
    let fixed = DensityStyle {
        range: ValueRange::Fixed(0.0, 10.0),
        ..st.clone()
    };
    let img = density_plot(&[0.0, 0.5, 1.0], 3, 1, &fixed);
    let (cx, cy) = l.cell_centre(2, 0);
    assert!(lum(img.get_pixel(cx, cy)) > 3 * 220);
}

#[test]
fn viridis_low_and_high_differ_in_hue() {
    let st = style(NodeShape::Square, Colormap::Viridis);
    let img = density_plot(&[0.0, 1.0], 2, 1, &st);
    let l = density_layout(2, 1, &st);
    let (x0, y0) = l.cell_centre(0, 0);
    let (x1, y1) = l.cell_centre(1, 0);
    let lo = rgb(img.get_pixel(x0, y0));
    let hi = rgb(img.get_pixel(x1, y1));
    assert!(lo[2] > lo[1], "low end purple-blue: {lo:?}");
    assert!(hi[1] > hi[2] && hi[0] > hi[2], "high end yellow: {hi:?}");
    // Not a grey map.
    assert!(lo[0] != lo[1] || lo[1] != lo[2]);
}

fn dark_pixels(img: &RgbaImage, y0: u32, y1: u32) -> usize {
    (y0..y1)
        .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| lum(img.get_pixel(x, y)) < 3 * 120)
        .count()
}

#[test]
fn legend_text_is_drawn() {
    let st = style(NodeShape::Square, Colormap::Grey);
    let l = density_layout(8, 8, &st);
    let values: Vec<f32> = (0..64).map(|i| i as f32 / 63.0).collect();
    let with = density_plot(&values, 8, 8, &st);
    let text_rows = (PAD, PAD + nsp::render::text::line_height(12.0));
    let n_with = dark_pixels(&with, text_rows.0, text_rows.1);
    assert!(n_with > 60, "label pixels: {n_with}");
    let without = density_plot(
        &values,
        8,
        8,
        &DensityStyle {
            label: None,
            ..st.clone()
        },
    );
    let n_without = dark_pixels(&without, text_rows.0, text_rows.1);
    assert!(
        n_without < n_with,
        "the range alone draws less: {n_without} vs {n_with}"
    );
    assert!(n_without > 20, "the range is drawn: {n_without}");
    assert!(l.grid_y > text_rows.1, "grid below the label");
}

#[test]
fn circles_leave_corners_to_the_background() {
    let sq = style(NodeShape::Square, Colormap::Grey);
    let ci = style(NodeShape::Circle, Colormap::Grey);
    let v = [1.0, 1.0, 1.0, 1.0];
    let a = density_plot(&v, 2, 2, &sq);
    let b = density_plot(&v, 2, 2, &ci);
    assert_eq!(a.dimensions(), b.dimensions());
    let l = density_layout(2, 2, &sq);
    let (x, y) = l.cell_origin(1, 1);
    assert_eq!(rgb(a.get_pixel(x, y)), [0, 0, 0], "square fills its corner");
    assert_eq!(rgb(b.get_pixel(x, y)), PANEL_BG, "circle leaves its corner");
    let (cx, cy) = l.cell_centre(1, 1);
    assert_eq!(
        rgb(b.get_pixel(cx, cy)),
        [0, 0, 0],
        "circle fills its centre"
    );
}

#[test]
fn environment_frame_size_is_stable_and_content_changes() {
    let s1 = scene([0.6, 0.6, 0.6]);
    let s2 = scene([1.4, -0.8, 0.3]);
    let f1 = environment_frame(&s1, &panels(0.0), 10);
    let f2 = environment_frame(&s2, &panels(1.3), 12);
    assert_eq!(f1.dimensions(), f2.dimensions());
    // Wild per-frame ranges do not change the size either.
    let mut big = panels(0.0);
    for p in &mut big {
        for v in &mut p.values {
            *v = *v * -1.0e6 - 123.0;
        }
    }
    let f3 = environment_frame(&s1, &big, 999_999);
    assert_eq!(f1.dimensions(), f3.dimensions());
    let differing = f1.pixels().zip(f2.pixels()).filter(|(a, b)| a != b).count();
    assert!(differing > 1000, "frames differ in {differing} pixels");
    // Same input, same picture.
    assert_eq!(f1, environment_frame(&s1, &panels(0.0), 10));
    // Modest size for the flip-book.
    assert!(
        f1.width() <= 1200 && f1.height() <= 700,
        "{:?}",
        f1.dimensions()
    );
}

#[test]
fn arm_is_drawn_where_the_scene_puts_it() {
    for angles in [[0.6, 0.6, 0.6], [1.9, -1.2, 0.9]] {
        let s = scene(angles);
        let img = world_view(&s, 300, 300);
        let t = WorldTransform::new(&s, PxRect::new(0, 0, 300, 300));
        for seg in &s.arm_segments {
            // Points along the middle of the segment, clear of the joints.
            for k in 3..=7 {
                let f = k as f32 / 10.0;
                let p = [
                    seg[0][0] + f * (seg[1][0] - seg[0][0]),
                    seg[0][1] + f * (seg[1][1] - seg[0][1]),
                ];
                let q = t.to_px(p);
                let px = img.get_pixel(q[0] as u32, q[1] as u32);
                assert_eq!(rgb(px), ARM_COLOUR, "arm at {p:?} -> {q:?}");
            }
        }
        // Joints are marked.
        let j = t.to_px(s.arm_segments[1][0]);
        assert_eq!(rgb(img.get_pixel(j[0] as u32, j[1] as u32)), JOINT_COLOUR);
        // Far from the arm: background.
        let q = t.to_px([3.0, -3.0]);
        assert_eq!(rgb(img.get_pixel(q[0] as u32, q[1] as u32)), WORLD_BG);
    }
    // In the frame, the world view sits where the layout says.
    let s = scene([0.6, 0.6, 0.6]);
    let ps = panels(0.0);
    let st = FrameStyle::default();
    let frame = environment_frame_styled(&s, &ps, 4, &st);
    let l = frame_layout(&ps, &st);
    let t = WorldTransform::new(&s, l.world_view);
    let seg = s.arm_segments[0];
    let mid = [(seg[0][0] + seg[1][0]) / 2.0, (seg[0][1] + seg[1][1]) / 2.0];
    let q = t.to_px(mid);
    assert_eq!(rgb(frame.get_pixel(q[0] as u32, q[1] as u32)), ARM_COLOUR);
}

#[test]
fn panels_show_their_values_in_the_frame() {
    let s = scene([0.6, 0.6, 0.6]);
    let mut ps = panels(0.0);
    // Visual: one saturated node at (3, 2), the rest zero.
    ps[1].values = vec![0.0; 256];
    ps[1].values[2 * 16 + 3] = 1.0;
    let st = FrameStyle {
        shape: NodeShape::Square,
        ..FrameStyle::default()
    };
    let frame = environment_frame_styled(&s, &ps, 4, &st);
    let l = frame_layout(&ps, &st);
    let r = l.panels[1];
    let dl = density_layout(16, 16, &ps[1].density_style(&st));
    let (cx, cy) = dl.cell_centre(3, 2);
    assert_eq!(rgb(frame.get_pixel(r.x + cx, r.y + cy)), [0, 0, 0]);
    let (cx, cy) = dl.cell_centre(4, 2);
    assert_eq!(rgb(frame.get_pixel(r.x + cx, r.y + cy)), [255, 255, 255]);
}

#[test]
fn mesh_of_meshes_puts_each_weight_in_its_cell() {
    // Source 3x2 (6 nodes), sink 2x2 (4 nodes).
    let rows = vec![vec![(0, 0.5)], vec![], vec![], vec![(4, 1.0), (5, 0.25)]];
    let m = Csr::from_rows(6, &rows);
    let st = WeightStyle::default();
    let img = mesh_of_meshes_styled(&[(&m, Sign::Excitatory)], 3, 2, 2, 2, &st);
    let l = mesh_layout(3, 2, 2, 2, &st);
    assert_eq!(img.dimensions(), (l.width, l.height));
    let at = |sink, src| {
        let (x, y) = l.cell_origin(sink, src);
        rgb(img.get_pixel(x + l.cell / 2, y + l.cell / 2))
    };
    assert_eq!(at(3, 4), [0, 0, 0], "strongest link black");
    let half = at(0, 0);
    assert!(
        half[0] > 100 && half[0] < 155,
        "half weight mid grey: {half:?}"
    );
    assert!(at(3, 5)[0] > half[0], "weaker link lighter");
    assert_eq!(at(1, 4), [255, 255, 255], "no link white");
    // Sink 3 is the bottom-right mesh, source 4 its bottom-middle cell.
    let (x, y) = l.cell_origin(3, 4);
    let (x0, y0) = l.cell_origin(0, 0);
    assert_eq!(x - x0, l.src_w as u32 * l.cell + l.gap + l.cell);
    assert_eq!(y - y0, l.src_h as u32 * l.cell + l.gap + l.cell);

    // An excitatory and an inhibitory class together: diverging colours.
    let inh = Csr::from_rows(6, &[vec![(1, 1.0)], vec![], vec![], vec![]]);
    let img = mesh_of_meshes_styled(
        &[(&m, Sign::Excitatory), (&inh, Sign::Inhibitory)],
        3,
        2,
        2,
        2,
        &st,
    );
    let at = |sink, src| {
        let (x, y) = l.cell_origin(sink, src);
        rgb(img.get_pixel(x + l.cell / 2, y + l.cell / 2))
    };
    let e = at(3, 4);
    let i = at(0, 1);
    assert!(e[0] > e[2] + 60, "excitatory red: {e:?}");
    assert!(i[2] > i[0] + 60, "inhibitory blue: {i:?}");
    assert_eq!(at(1, 4), Scheme::Diverging.background());

    // Thesis grey with both signs: excitatory dark, inhibitory light.
    let grey_st = WeightStyle {
        map: WeightMap::Grey,
        ..WeightStyle::default()
    };
    let img = mesh_of_meshes_styled(
        &[(&m, Sign::Excitatory), (&inh, Sign::Inhibitory)],
        3,
        2,
        2,
        2,
        &grey_st,
    );
    let at = |sink, src| {
        let (x, y) = l.cell_origin(sink, src);
        lum(img.get_pixel(x + l.cell / 2, y + l.cell / 2))
    };
    let none = at(1, 4);
    assert!(at(3, 4) < none && none < at(0, 1), "exc < none < inh");
}

#[test]
fn full_20x20_self_connection_stays_legible() {
    let n = 400;
    let rows: Vec<Vec<(u32, f32)>> = (0..n)
        .map(|r| {
            (0..n as u32)
                .map(|c| (c, ((r as u32 * 7 + c) % 13) as f32 / 12.0))
                .collect()
        })
        .collect();
    let m = Csr::from_rows(n, &rows);
    assert_eq!(m.nnz(), 160_000);
    let t = Instant::now();
    let img = mesh_of_meshes(&[(&m, Sign::Excitatory)], 20, 20, 20, 20);
    let took = t.elapsed();
    println!(
        "160,000-link mesh-of-meshes {:?} in {took:?}",
        img.dimensions()
    );
    let l = mesh_layout(20, 20, 20, 20, &WeightStyle::default());
    assert!(l.cell >= 2, "cells of {} px", l.cell);
    assert!(l.gap >= 1);
    assert!(
        img.width() >= 800 && img.width() <= 2000,
        "{:?}",
        img.dimensions()
    );
    assert!(img.height() >= 800 && img.height() <= 2000);
    assert!(took.as_secs_f64() < 5.0, "took {took:?}");
    // The last link of the last mesh is where the layout says.
    let (x, y) = l.cell_origin(399, 399);
    let want = ((399 * 7 + 399) % 13) as f32 / 12.0;
    let got = 255 - img.get_pixel(x, y).0[0] as i32;
    assert!((got - (want * 255.0) as i32).abs() <= 2, "{got} vs {want}");
    // The connectivity matrix of the same links.
    let cm = connectivity_matrix(&[(&m, Sign::Excitatory)]);
    let ml = matrix_layout(400, 400, &WeightStyle::default());
    assert_eq!(cm.dimensions(), (ml.width, ml.height));
    let (x, y) = ml.cell_origin(5, 9);
    let want = ((5 * 7 + 9) % 13) as f32 / 12.0;
    let got = 255 - cm.get_pixel(x, y).0[0] as i32;
    assert!((got - (want * 255.0) as i32).abs() <= 2);
}

#[test]
fn weights_file_renders_as_mesh_or_matrix() {
    let d = scratch("wfile");
    // A 4x4 sheet onto itself: nearest neighbours.
    let rows: Vec<Vec<(u32, f32)>> = (0..16)
        .map(|i| {
            let (x, y) = (i % 4, i / 4);
            (0..16u32)
                .filter(|&j| {
                    let (u, v) = ((j % 4) as i32, (j / 4) as i32);
                    (u - x).abs() + (v - y).abs() <= 1
                })
                .map(|j| (j, 1.0))
                .collect()
        })
        .collect();
    let m = Csr::from_rows(16, &rows);
    let npz = d.join("l.exc.npz");
    nsp::record::npz::write_csr(&npz, &m).unwrap();
    let png = d.join("l.png");
    render_weights_file(&npz, &png, None, None).unwrap();
    let img = image::open(&png).unwrap().to_rgba8();
    let st = WeightStyle::titled("l.exc");
    let l = mesh_layout(4, 4, 4, 4, &st);
    assert_eq!(
        img.dimensions(),
        (l.width, l.height),
        "square sheets guessed"
    );
    let (x, y) = l.cell_origin(5, 6);
    assert_eq!(rgb(img.get_pixel(x, y)), [0, 0, 0]);
    let (x, y) = l.cell_origin(5, 15);
    assert_eq!(rgb(img.get_pixel(x, y)), [255, 255, 255]);
    // Given shapes win; 2x8 sheets.
    render_weights_file(&npz, &png, Some((2, 8)), Some((8, 2))).unwrap();
    let img = image::open(&png).unwrap().to_rgba8();
    let l = mesh_layout(2, 8, 8, 2, &st);
    assert_eq!(img.dimensions(), (l.width, l.height));
    // Wrong shapes are refused.
    assert!(render_weights_file(&npz, &png, Some((3, 3)), None).is_err());
    // Not square: the connectivity matrix.
    let m = Csr::from_rows(6, &[vec![(0, 1.0)], vec![(5, 0.5)], vec![]]);
    let npz = d.join("odd.exc.npz");
    nsp::record::npz::write_csr(&npz, &m).unwrap();
    render_weights_file(&npz, &png, None, None).unwrap();
    let img = image::open(&png).unwrap().to_rgba8();
    let ml = matrix_layout(3, 6, &WeightStyle::titled("odd.exc"));
    assert_eq!(img.dimensions(), (ml.width, ml.height));
    let (x, y) = ml.cell_origin(0, 0);
    assert_eq!(rgb(img.get_pixel(x, y)), [0, 0, 0]);
}

#[test]
fn weights_file_takes_shapes_and_signs_from_the_manifest() {
    let d = scratch("manifest");
    std::fs::create_dir_all(d.join("links/final")).unwrap();
    std::fs::write(
        d.join("manifest.json"),
        r#"{"model": {"areas": [{"name": "a", "size": [3, 2]}, {"name": "b", "size": [1, 2]}],
            "links": [{"name": "ab", "from": "a", "to": "b",
                       "classes": [{"name": "inh", "sign": "inhibitory"}]}]}}"#,
    )
    .unwrap();
    let m = Csr::from_rows(6, &[vec![(4, 1.0)], vec![]]);
    let npz = d.join("links/final/ab.inh.npz");
    nsp::record::npz::write_csr(&npz, &m).unwrap();
    let png = d.join("ab.png");
    render_weights_file(&npz, &png, None, None).unwrap();
    let img = image::open(&png).unwrap().to_rgba8();
    let l = mesh_layout(3, 2, 1, 2, &WeightStyle::titled("ab.inh"));
    assert_eq!(img.dimensions(), (l.width, l.height));
    // Inhibitory alone: lighter than the mid-grey background.
    let (x, y) = l.cell_origin(0, 4);
    assert_eq!(rgb(img.get_pixel(x, y)), [255, 255, 255]);
    let (x, y) = l.cell_origin(0, 0);
    assert_eq!(rgb(img.get_pixel(x, y)), Scheme::GreySigned.background());
}

#[test]
fn gif_has_one_frame_per_input() {
    let d = scratch("gif");
    let mut paths = Vec::new();
    for k in 0..5 {
        let f = environment_frame(&scene([0.3 * k as f32, 0.5, 0.2]), &panels(k as f32), k);
        let p = d.join(format!("frame_{k:06}.png"));
        save_png(&f, &p).unwrap();
        paths.push(p);
    }
    // A repeated frame still counts.
    paths.push(paths[4].clone());
    let out = d.join("animation.gif");
    write_gif(&paths, &out, 100).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&out).unwrap());
    let dec = image::codecs::gif::GifDecoder::new(file).unwrap();
    let frames = dec.into_frames().collect_frames().unwrap();
    assert_eq!(frames.len(), 6);
    // Frames decode to the full size and show the pictures.
    let first = image::open(&paths[0]).unwrap().to_rgba8();
    let g0 = frames[0].buffer();
    assert_eq!(g0.dimensions(), first.dimensions());
    let g4 = frames[4].buffer();
    assert_ne!(g0, g4, "frames differ");
    assert_eq!(frames[4].buffer(), frames[5].buffer());
    // The palette keeps colours close (exact for black and white).
    let close = first
        .pixels()
        .zip(g0.pixels())
        .filter(|(a, b)| (0..3).all(|k| (a.0[k] as i32 - b.0[k] as i32).abs() <= 26))
        .count();
    assert!(close as f64 > 0.99 * first.pixels().len() as f64);
    let (num, den) = frames[1].delay().numer_denom_ms();
    assert_eq!(num / den, 100);
    // No frames: an error, no file.
    assert!(write_gif(&[], &d.join("none.gif"), 100).is_err());
    assert!(!d.join("none.gif").exists());
}

fn non_white(img: &RgbaImage) -> usize {
    img.pixels().filter(|p| lum(p) < 3 * 200).count()
}

#[test]
fn line_plot_and_heat_map_draw_axes_text_and_data() {
    let d = scratch("plots");
    let s1: Vec<(f64, f64)> = (0..100)
        .map(|i| (i as f64, (i as f64 * 0.1).sin()))
        .collect();
    let s2: Vec<(f64, f64)> = (0..100)
        .map(|i| (i as f64, (i as f64 * 0.1).cos()))
        .collect();
    let p = d.join("line.png");
    line_plot(
        &p,
        "Node 5 stages",
        "cycle",
        "value",
        &[("output", s1.clone()), ("activation", s2)],
    )
    .unwrap();
    let img = image::open(&p).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), plot::PLOT_SIZE);
    // Title text in the top band.
    let title_band = (0..30u32)
        .flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| lum(img.get_pixel(x, y)) < 300)
        .count();
    assert!(title_band > 100, "title pixels: {title_band}");
    // Both series' colours appear.
    let has = |c: [u8; 3]| img.pixels().any(|p| rgb(p) == c);
    assert!(has([31, 119, 180]) && has([255, 127, 14]));
    let empty = plot::line_plot_image("Empty", "x", "y", &[("none", Vec::new())]).unwrap();
    assert!(non_white(&img) > non_white(&empty));

    let values: Vec<f32> = (0..50 * 20).map(|i| (i % 50) as f32 / 49.0).collect();
    let h = HeatMap {
        title: "Visual output",
        x_label: "cycle",
        y_label: "node",
        value_label: "output",
        values: &values,
        cols: 50,
        rows: 20,
        x_range: (0.0, 50.0),
        y_range: (0.0, 20.0),
        colormap: Colormap::Viridis,
        range: None,
    };
    let p = d.join("heat.png");
    heat_map(&p, &h).unwrap();
    let img = image::open(&p).unwrap().to_rgba8();
    let viridis_end = colormap::viridis(1.0);
    let near = |a: [u8; 3], b: [u8; 3]| (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= 3);
    assert!(img.pixels().any(|p| near(rgb(p), viridis_end)));
    assert!(img.pixels().any(|p| near(rgb(p), colormap::viridis(0.0))));
    let bad = HeatMap {
        values: &values[..10],
        ..h.clone()
    };
    assert!(heat_map(&p, &bad).is_err());
}

#[test]
fn png_writes_are_whole() {
    let d = scratch("png");
    let p = d.join("a.png");
    let img = density_plot(&[0.0, 1.0, 0.5, 0.2], 2, 2, &DensityStyle::default());
    save_png(&img, &p).unwrap();
    assert_eq!(image::open(&p).unwrap().to_rgba8(), img);
    let names: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
    assert_eq!(names.len(), 1, "no temporary left behind");
}

/// Writes sample pictures for the docs:
/// `NSP_RENDER_SAMPLES=DIR cargo test --release --test render -- --ignored samples`.
#[test]
#[ignore]
fn samples() {
    let Some(dir) = std::env::var_os("NSP_RENDER_SAMPLES") else {
        return;
    };
    let d = PathBuf::from(dir);
    std::fs::create_dir_all(&d).unwrap();
    let s = scene([0.6, 0.6, 0.6]);
    save_png(
        &environment_frame(&s, &panels(0.0), 42),
        &d.join("frame.png"),
    )
    .unwrap();
    let vir = FrameStyle {
        colormap: Colormap::Viridis,
        shape: NodeShape::Square,
        title: Some("neurobot2".into()),
        ..FrameStyle::default()
    };
    save_png(
        &environment_frame_styled(&s, &panels(0.0), 42, &vir),
        &d.join("frame_viridis.png"),
    )
    .unwrap();
    // Lateral inhibition on a 20x20 sheet: excitatory centre, inhibitory ring.
    let (w, h) = (20i32, 20i32);
    let mirror = |v: i32, n: i32| {
        if v < 0 {
            -v
        } else if v >= n {
            2 * n - 2 - v
        } else {
            v
        }
    };
    let mut exc = vec![Vec::new(); 400];
    let mut inh = vec![Vec::new(); 400];
    for i in 0..400i32 {
        let (x, y) = (i % w, i / w);
        let mut e = std::collections::BTreeMap::new();
        let mut n = std::collections::BTreeMap::new();
        for dy in -4..=4i32 {
            for dx in -4..=4i32 {
                let d2 = (dx * dx + dy * dy) as f32;
                let p = (-d2 / 2.0).exp() - 0.5 * (-d2 / 8.0).exp();
                let j = (mirror(y + dy, h) * w + mirror(x + dx, w)) as u32;
                if p > 0.05 {
                    *e.entry(j).or_insert(0.0) += p;
                } else if p < -0.05 {
                    *n.entry(j).or_insert(0.0) += -p;
                }
            }
        }
        exc[i as usize] = e.into_iter().collect();
        inh[i as usize] = n.into_iter().collect();
    }
    let e = Csr::from_rows(400, &exc);
    let n = Csr::from_rows(400, &inh);
    let both = [(&e, Sign::Excitatory), (&n, Sign::Inhibitory)];
    save_png(
        &mesh_of_meshes_styled(&both, 20, 20, 20, 20, &WeightStyle::titled("vc2vc")),
        &d.join("mesh_diverging.png"),
    )
    .unwrap();
    let grey = WeightStyle {
        map: WeightMap::Grey,
        ..WeightStyle::titled("vc2vc")
    };
    save_png(
        &mesh_of_meshes_styled(&both, 20, 20, 20, 20, &grey),
        &d.join("mesh_grey.png"),
    )
    .unwrap();
    save_png(
        &connectivity_matrix_styled(&both, &WeightStyle::titled("vc2vc")),
        &d.join("matrix.png"),
    )
    .unwrap();
    let st = DensityStyle {
        label: Some(stage_label("visual", Stage::Output)),
        ..DensityStyle::default()
    };
    save_png(
        &density_plot(&panels(0.0)[1].values, 16, 16, &st),
        &d.join("density.png"),
    )
    .unwrap();
    let values: Vec<f32> = (0..100 * 16)
        .map(|i| 0.5 + 0.5 * ((i % 100) as f32 * 0.1 + (i / 100) as f32 * 0.4).sin())
        .collect();
    heat_map(
        &d.join("heat.png"),
        &HeatMap {
            title: "Visual output over time",
            x_label: "cycle",
            y_label: "node",
            value_label: "output",
            values: &values,
            cols: 100,
            rows: 16,
            x_range: (0.0, 100.0),
            y_range: (0.0, 16.0),
            colormap: Colormap::Viridis,
            range: None,
        },
    )
    .unwrap();
    let s1: Vec<(f64, f64)> = (0..200)
        .map(|i| (i as f64, (i as f64 * 0.05).sin()))
        .collect();
    line_plot(
        &d.join("line.png"),
        "Node stages",
        "cycle",
        "value",
        &[("output", s1)],
    )
    .unwrap();
}

#[test]
fn weight_figures_too_large_to_draw_are_left_out() {
    // a2b's mesh-of-meshes would be 200 x (100 + 1) cells wide, more than
    // render::MAX_PICTURE_SIDE: drawn, a model like edelman (lgn -> v1,
    // 33031 x 33053 pixels) took a run past the machine's memory.
    let model = nsp::model::Model::from_json(
        r#"{"name": "wide", "seed": 1,
            "areas": [{"name": "a", "size": [100, 1], "kind": "input"},
                      {"name": "b", "size": [200, 1], "kind": "cortical"},
                      {"name": "c", "size": [10, 1], "kind": "cortical"}],
            "links": [{"name": "a2b", "from": "a", "to": "b", "growth": "weighted",
                       "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0, "peak": 1.0},
                       "classes": [{"name": "exc", "sign": "excitatory", "weight": {"constant": 1.0}}]},
                      {"name": "a2c", "from": "a", "to": "c", "growth": "weighted",
                       "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0, "peak": 1.0},
                       "classes": [{"name": "exc", "sign": "excitatory", "weight": {"constant": 1.0}}]}]}"#,
    )
    .unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let d = scratch("figures-too-large");
    let written = write_weight_figures(&net, None, &d, "initial").unwrap();
    assert_eq!(written, vec![d.join("a2c.exc.initial.png")]);
    assert!(!d.join("a2b.exc.initial.png").exists());
    let (w, h) = image::image_dimensions(&written[0]).unwrap();
    assert!(
        w as u64 <= nsp::render::MAX_PICTURE_SIDE && h > 0,
        "{w} x {h}"
    );
}

#[test]
fn default_model_weight_figures_show_lateral_inhibition() {
    let model = nsp::model::Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let d = scratch("figures");
    let written = write_weight_figures(&net, None, &d, "initial").unwrap();
    for c in &net.classes {
        let p = d.join(format!("{}.initial.png", c.name));
        assert!(written.contains(&p) && p.is_file(), "{p:?}");
    }
    let vc2vc = d.join("vc2vc.initial.png");
    assert!(written.contains(&vc2vc), "paired figure: {written:?}");
    let img = image::open(&vc2vc).unwrap().to_rgba8();
    let visual = &net.areas[net.area_index("visual").unwrap()];
    let (w, h) = (visual.width, visual.height);
    let l = mesh_layout(w, h, w, h, &WeightStyle::titled("vc2vc initial"));
    assert_eq!(img.dimensions(), (l.width, l.height));
    // The mesh of a central sink node: excitatory (red) next to it,
    // inhibitory (blue) further out.
    let (cx, cy) = (w / 2, h / 2);
    let sink = cy * w + cx;
    let (mut near_red, mut near_blue, mut far_blue, mut far_red) = (0, 0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let (px, py) = l.cell_origin(sink, y * w + x);
            let c = rgb(img.get_pixel(px + l.cell / 2, py + l.cell / 2));
            let (red, blue) = (
                c[0] as i32 > c[2] as i32 + 40,
                c[2] as i32 > c[0] as i32 + 40,
            );
            let d = (((x as i32 - cx as i32).pow(2) + (y as i32 - cy as i32).pow(2)) as f32).sqrt();
            if d <= 1.0 {
                near_red += red as u32;
                near_blue += blue as u32;
            } else if d >= 3.0 {
                far_blue += blue as u32;
                far_red += red as u32;
            }
        }
    }
    assert!(
        near_red >= 3,
        "excitatory centre: {near_red} of 4 neighbours"
    );
    assert_eq!(near_blue, 0, "no inhibition next to the node");
    assert!(far_blue >= 3, "inhibitory ring: {far_blue} cells");
    assert!(far_red < far_blue, "ring mostly inhibitory: {far_red} red");
}
