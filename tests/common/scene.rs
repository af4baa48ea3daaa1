//! A small environment scene and its density panels, drawn by the render
//! tests (tests/render.rs) and timed by `benches/timing.rs frame_time`.

use nsp::model::ObjectShape;
use nsp::render::PanelImage;
use nsp::state::Stage;
use nsp::world::{ObjectNow, Scene};

/// An arm of three segments from the origin with the given joint angles.
pub fn arm(angles: [f32; 3]) -> Vec<[[f32; 2]; 2]> {
    let lengths = [1.2, 1.0, 0.8];
    let (mut p, mut a) = ([0.0f32, 0.0], 0.0f32);
    let mut segs = Vec::new();
    for (l, da) in lengths.iter().zip(angles) {
        a += da;
        let q = [p[0] + l * a.cos(), p[1] + l * a.sin()];
        segs.push([p, q]);
        p = q;
    }
    segs
}

pub fn scene(angles: [f32; 3]) -> Scene {
    Scene {
        bounds: [-4.0, -4.0, 4.0, 4.0],
        arm_segments: arm(angles),
        arm_width: 0.25,
        objects: vec![ObjectNow {
            shape: ObjectShape::Disc,
            center: [-2.0, 2.0],
            radius: 0.5,
            size: [1.0, 1.0],
            velocity: [0.0, 0.0],
        }],
        view: Some(([-3.5, -3.5], [7.0, 7.0])),
    }
}

pub fn panels(phase: f32) -> Vec<PanelImage> {
    let sheet = |w: usize, h: usize, k: f32| -> Vec<f32> {
        (0..w * h)
            .map(|i| (0.5 + 0.5 * ((i as f32) * 0.37 + k + phase).sin()).clamp(0.0, 1.0))
            .collect()
    };
    vec![
        PanelImage::new("retina", Stage::Output, 16, 16, sheet(16, 16, 0.0)),
        PanelImage::new("visual", Stage::Output, 16, 16, sheet(16, 16, 1.0)),
        PanelImage::new("motor", Stage::Activation, 16, 16, sheet(16, 16, 2.0)),
        PanelImage::new("sender", Stage::Output, 6, 1, sheet(6, 1, 3.0))
            .with_range(Some([0.0, 1.0])),
        PanelImage::new("oscillator", Stage::Output, 6, 1, sheet(6, 1, 4.0)),
    ]
}
