//! The world (equations.md section 6): eye coverage and orientation, arm
//! dynamics, limits and collisions, oscillator phases, bouncing objects and
//! the checkpoint round trip.

use nsp::model::Model;
use nsp::model::ObjectShape;
use nsp::world::sweep::{self, Body, Surroundings};
use nsp::world::{Eye, MoveOutcome, ObjectNow, RefuseReason, Shape, World, WorldState};
use serde_json::{json, Value};
use std::f32::consts::PI;

/// A model with a sender for `joints` joints, a retina of `retina` nodes, a
/// 6-node oscillator area and the given world.
fn model(joints: usize, retina: [u32; 2], world: Value) -> Model {
    Model::from_value(json!({
        "name": "t",
        "areas": [
            {"name": "retina", "size": retina, "kind": "input"},
            {"name": "sender", "size": [2 * joints, 1], "kind": "sender"},
            {"name": "osc", "size": [6, 1], "kind": "input"}
        ],
        "world": world
    }))
    .expect("test model")
}

/// A world with only an arm (and an eye on a 16x16 retina).
fn arm_world(arm: Value) -> World {
    let joints = arm["lengths"].as_array().map_or(3, Vec::len);
    World::new(&model(
        joints,
        [16, 16],
        json!({"arm": arm, "eye": {"retina": "retina", "origin": [-4, -4], "size": [8, 8]}}),
    ))
}

/// Sum of `output * cell area`: the area the image says is covered.
fn covered_area(eye: &Eye, image: &[f32]) -> f32 {
    let cell = eye.size[0] / eye.width as f32 * eye.size[1] / eye.height as f32;
    image.iter().sum::<f32>() * cell
}

fn rel(a: f32, b: f32) -> f32 {
    (a - b).abs() / b.abs()
}

fn capsule_area(len: f32, width: f32) -> f32 {
    len * width + PI * (width / 2.0).powi(2)
}

#[test]
fn a_horizontal_segment_covers_its_area() {
    // One horizontal segment of length 3 and width 0.6 seen by the eye.
    let w = World::new(&model(
        1,
        [32, 32],
        json!({
            "arm": {"sender": "sender", "lengths": [3.0], "width": 0.6, "base": [-1.7, 0.1],
                    "angles": [0.0], "limits": [[-1.0, 1.0]]},
            "eye": {"retina": "retina", "origin": [-4, -4], "size": [8, 8], "supersample": 0}
        }),
    ));
    let (_, image) = w.eye_image().expect("eye");
    let got = covered_area(w.eye().unwrap(), &image);
    let want = capsule_area(3.0, 0.6);
    assert!(rel(got, want) < 0.02, "covered {got}, capsule area {want}");
    assert!(image.iter().all(|&v| (0.0..=1.0).contains(&v)));
    // Cells in the middle of the segment (y 0..0.25) are fully covered.
    assert!(image.iter().any(|&v| v > 0.999));

    // The same, diagonal, point sampled 4x4 and 8x8.
    for s in [4, 8] {
        let eye = Eye::with_view([-4.0, -4.0], [8.0, 8.0], 32, 32, s);
        let shape = Shape::Capsule {
            a: [-1.3, -1.1],
            b: [1.4, 1.2],
            radius: 0.2,
        };
        let got = covered_area(&eye, &eye.image(&[shape]));
        let want = shape.area();
        assert!(
            rel(got, want) < 0.02,
            "s {s}: covered {got}, capsule area {want}"
        );
    }
}

#[test]
fn a_disc_covers_pi_r_squared() {
    for s in [0, 4, 5] {
        let eye = Eye::with_view([-4.0, -3.0], [8.0, 6.0], 32, 24, s);
        let disc = Shape::Disc {
            center: [0.37, -0.21],
            radius: 1.3,
        };
        let got = covered_area(&eye, &eye.image(&[disc]));
        let want = PI * 1.3 * 1.3;
        assert!(rel(got, want) < 0.02, "s {s}: covered {got}, pi r^2 {want}");
    }
}

#[test]
fn overlapping_shapes_count_once() {
    let eye = Eye::with_view([-4.0, -4.0], [8.0, 8.0], 20, 20, 0);
    let disc = Shape::Disc {
        center: [0.0, 0.0],
        radius: 1.0,
    };
    let one = covered_area(&eye, &eye.image(&[disc]));
    let twice = covered_area(&eye, &eye.image(&[disc, disc]));
    assert!(rel(twice, one) < 1e-5, "one {one}, twice {twice}");
    assert!(eye.image(&[disc, disc]).iter().all(|&v| v <= 1.0));
}

#[test]
fn coverage_is_consistent_across_retina_sizes() {
    let shapes = [
        Shape::Capsule {
            a: [-2.0, -1.0],
            b: [0.5, 1.5],
            radius: 0.3,
        },
        Shape::Disc {
            center: [2.0, -2.0],
            radius: 0.8,
        },
        Shape::Rect {
            min: [1.0, 1.0],
            max: [2.5, 2.2],
        },
    ];
    let want: f32 = shapes.iter().map(Shape::area).sum();
    for (size, s) in [
        ([7, 5], 0),
        ([40, 40], 0),
        ([40, 40], 4),
        ([16, 16], 8),
        ([1, 1], 0),
    ] {
        let eye = Eye::with_view([-4.0, -4.0], [8.0, 8.0], size[0], size[1], s);
        let image = eye.image(&shapes);
        assert_eq!(image.len(), size[0] * size[1]);
        let got = covered_area(&eye, &image);
        assert!(
            rel(got, want) < 0.02,
            "{size:?} s {s}: covered {got}, want {want}"
        );
    }
}

#[test]
fn shapes_partly_outside_the_view_are_clipped() {
    let eye = Eye::with_view([0.0, 0.0], [4.0, 4.0], 16, 16, 0);
    // A square half outside the right edge: half its area is seen.
    let rect = Shape::Rect {
        min: [3.0, 1.0],
        max: [5.0, 3.0],
    };
    let got = covered_area(&eye, &eye.image(&[rect]));
    assert!(rel(got, 2.0) < 0.01, "covered {got}");
    let far = Shape::Disc {
        center: [10.0, 10.0],
        radius: 1.0,
    };
    assert!(eye.image(&[far]).iter().all(|&v| v == 0.0));
}

#[test]
fn the_retina_looks_like_the_world() {
    // 10 x 6 retina, view [0,10] x [0,6]: one world unit per cell. A disc in
    // the upper left of the view lights cells of small x and small y.
    let eye = Eye::with_view([0.0, 0.0], [10.0, 6.0], 10, 6, 4);
    let disc = Shape::Disc {
        center: [1.5, 4.5],
        radius: 0.9,
    };
    let image = eye.image(&[disc]);
    let (w, _) = (10, 6);
    let lit: Vec<(usize, usize)> = (0..image.len())
        .filter(|&i| image[i] > 0.0)
        .map(|i| (i % w, i / w))
        .collect();
    assert!(!lit.is_empty());
    for &(x, y) in &lit {
        assert!(
            x <= 2 && y <= 2,
            "cell ({x}, {y}) lit by a disc in the upper left"
        );
    }
    // The disc's centre cell, x = 1, y = 1 (world y 4..5 is the second row
    // from the top), is fully covered.
    assert!(image[w + 1] > 0.99, "{image:?}");
    assert_eq!(eye.cell_rect(1, 1), [1.0, 4.0, 2.0, 5.0]);

    // A rectangle at the lower right lights the last cells.
    let rect = Shape::Rect {
        min: [8.0, 0.0],
        max: [10.0, 1.0],
    };
    let image = eye.image(&[rect]);
    let lit: Vec<usize> = (0..image.len()).filter(|&i| image[i] > 0.5).collect();
    assert_eq!(lit, vec![5 * w + 8, 5 * w + 9]);
}

#[test]
fn a_joint_pushed_past_its_limit_stops_at_the_limit() {
    let mut w = arm_world(json!({
        "sender": "sender", "lengths": [1.0], "angles": [0.9], "limits": [[-1.0, 1.0]],
        "gain": 0.5, "decay": 0.7, "change": 0.3, "v_floor": -0.2, "v_ceiling": 0.2
    }));
    let push = [1.0, 0.0];
    // v = 0.06 -> angle 0.96; v = 0.102 would pass 1.0.
    assert_eq!(w.output_effect(&push), Some(MoveOutcome::Moved));
    assert_eq!(
        w.output_effect(&push),
        Some(MoveOutcome::StoppedAtLimit(vec![0]))
    );
    let arm = w.arm().unwrap();
    assert_eq!(arm.angles(), &[1.0]);
    assert_eq!(arm.velocities(), &[0.0]);
    // Pushing on keeps it there; pulling back moves it off the limit.
    assert_eq!(
        w.output_effect(&push),
        Some(MoveOutcome::StoppedAtLimit(vec![0]))
    );
    assert_eq!(w.arm().unwrap().angles(), &[1.0]);
    assert_eq!(w.output_effect(&[0.0, 1.0]), Some(MoveOutcome::Moved));
    assert!(w.arm().unwrap().angles()[0] < 1.0);
}

#[test]
fn the_velocity_follows_decay_and_change() {
    let (gain, decay, change, lo, hi) = (0.8f32, 0.6f32, 0.25f32, -0.1f32, 0.15f32);
    let mut w = arm_world(json!({
        "sender": "sender", "lengths": [1.0], "angles": [0.0], "limits": [[-3.0, 3.0]],
        "gain": gain, "decay": decay, "change": change, "v_floor": lo, "v_ceiling": hi
    }));
    let drives = [
        (0.9, 0.1),
        (0.6, 0.5),
        (0.6, 0.5),
        (0.0, 1.0),
        (0.2, 0.3),
        (0.5, 0.5),
    ];
    let (mut angle, mut v) = (0.0f32, 0.0f32);
    for (k, (ag, ant)) in drives.into_iter().enumerate() {
        let target = (gain * (ag - ant)).clamp(lo, hi);
        v = decay * v + change * target;
        angle += v;
        w.output_effect(&[ag, ant]);
        let arm = w.arm().unwrap();
        assert!(
            (arm.velocities()[0] - v).abs() < 1e-6,
            "step {k}: v {} want {v}",
            arm.velocities()[0]
        );
        assert!(
            (arm.angles()[0] - angle).abs() < 1e-6,
            "step {k}: angle {} want {angle}",
            arm.angles()[0]
        );
    }
}

/// A three-joint arm that folds hard in one step when joint 1 is driven.
fn folding_arm(objects: Value) -> World {
    World::new(&model(
        3,
        [8, 8],
        json!({
            "arm": {"sender": "sender", "lengths": [1.0, 0.3, 1.0], "width": 0.2,
                    "angles": [0.0, 0.0, 0.0], "limits": [[-3.1, 3.1], [-3.1, 3.1], [-3.1, 3.1]],
                    "gain": 10.0, "decay": 0.5, "change": 1.0, "v_floor": -3.0, "v_ceiling": 3.0},
            "objects": objects
        }),
    ))
}

#[test]
fn a_self_intersecting_move_is_refused() {
    let mut w = folding_arm(json!([]));
    let moving = WorldState {
        angles: vec![0.0, 0.0, 0.0],
        velocities: vec![0.01, 0.0, 0.02],
        objects: vec![],
    };
    w.try_set_state(&moving).unwrap();
    // Joint 1 to 3 rad folds segment 2 back over segment 0.
    let fold = [0.5, 0.5, 1.0, 0.7, 0.5, 0.5];
    let out = w.output_effect(&fold);
    assert_eq!(
        out,
        Some(MoveOutcome::Refused(RefuseReason::SelfIntersection {
            segments: [0, 2]
        }))
    );
    let arm = w.arm().unwrap();
    assert_eq!(arm.angles(), &[0.0, 0.0, 0.0]);
    assert_eq!(arm.velocities(), &[0.0, 0.0, 0.0]);
    // A gentler bend of the same joint is taken.
    assert_eq!(
        w.output_effect(&[0.5, 0.5, 0.6, 0.5, 0.5, 0.5]),
        Some(MoveOutcome::Moved)
    );
    assert!(w.arm().unwrap().angles()[1] > 0.5);
}

#[test]
fn a_move_into_an_object_is_refused() {
    for object in [
        json!({"shape": "disc", "center": [0.6, 0.6], "radius": 0.2}),
        json!({"shape": "rect", "center": [0.6, 0.6], "size": [0.3, 0.3]}),
    ] {
        let mut w = folding_arm(json!([object]));
        // Joint 0 up by 1 rad swings segment 0 into the object.
        let swing = [0.6, 0.5, 0.5, 0.5, 0.5, 0.5];
        let out = w.output_effect(&swing);
        assert_eq!(
            out,
            Some(MoveOutcome::Refused(RefuseReason::Object {
                segment: 0,
                object: 0
            })),
            "{object}"
        );
        assert_eq!(w.arm().unwrap().angles(), &[0.0, 0.0, 0.0]);
        assert_eq!(w.arm().unwrap().velocities(), &[0.0, 0.0, 0.0]);
        // Swinging the other way is free.
        assert_eq!(
            w.output_effect(&[0.5, 0.6, 0.5, 0.5, 0.5, 0.5]),
            Some(MoveOutcome::Moved)
        );
        assert!(w.arm().unwrap().angles()[0] < -0.5);
    }
}

#[test]
fn an_arm_already_touching_an_object_can_move_away() {
    // The object sits on segment 0 from the start: moving is still allowed,
    // and reported contacts show the touch.
    let mut w = folding_arm(json!([{"shape": "disc", "center": [0.5, 0.05], "radius": 0.2}]));
    assert_eq!(w.arm().unwrap().contacts(&w.surroundings()).len(), 1);
    assert_eq!(
        w.output_effect(&[0.5, 0.6, 0.5, 0.5, 0.5, 0.5]),
        Some(MoveOutcome::Moved)
    );
}

/// A one-joint arm of length 2 at `angle`, thin (width 0.05), whose joint
/// turns by `10 * (agonist - antagonist)` radians in one move (up to 3).
fn fast_arm(angle: f32, world: Value) -> World {
    let mut world = world;
    world["arm"] = json!({
        "sender": "sender", "lengths": [2.0], "width": 0.05, "angles": [angle],
        "limits": [[-3.0, 3.0]], "gain": 10.0, "decay": 0.0, "change": 1.0,
        "v_floor": -3.0, "v_ceiling": 3.0
    });
    World::new(&model(1, [8, 8], world))
}

/// Whether the arm, with its angles set to `angles`, touches anything.
fn end_touches(w: &World, angles: &[f32]) -> bool {
    let mut arm = w.arm().unwrap().clone();
    arm.set_motion(angles, &vec![0.0; angles.len()]);
    !arm.contacts(&w.surroundings()).is_empty()
}

#[test]
fn a_fast_joint_does_not_pass_through_a_thin_object() {
    // A rectangle 0.02 thick across the path at x = 1.5; the joint swings
    // from -0.5 to +0.5 rad in one move. Neither end touches it, so the old
    // end-only check let the segment pass through.
    for thin in [
        json!({"shape": "rect", "center": [1.5, 0.0], "size": [0.02, 0.4]}),
        json!({"shape": "disc", "center": [1.2, 0.05], "radius": 0.01}),
    ] {
        let mut w = fast_arm(-0.5, json!({"objects": [thin]}));
        assert!(
            !end_touches(&w, &[-0.5]) && !end_touches(&w, &[0.5]),
            "{thin}"
        );
        assert_eq!(
            w.output_effect(&[0.55, 0.45]),
            Some(MoveOutcome::Refused(RefuseReason::Object {
                segment: 0,
                object: 0
            })),
            "{thin}"
        );
        assert_eq!(w.arm().unwrap().angles(), &[-0.5]);
        assert_eq!(w.arm().unwrap().velocities(), &[0.0]);
        // Control: the same swing away from the object is taken.
        assert_eq!(w.output_effect(&[0.45, 0.55]), Some(MoveOutcome::Moved));
        assert!((w.arm().unwrap().angles()[0] + 1.5).abs() < 1e-6);
    }
    // Control: with no object the same fast swing is taken whole.
    let mut w = fast_arm(-0.5, json!({}));
    assert_eq!(w.output_effect(&[0.55, 0.45]), Some(MoveOutcome::Moved));
    assert!((w.arm().unwrap().angles()[0] - 0.5).abs() < 1e-6);
}

#[test]
fn a_fold_through_itself_is_refused_though_both_ends_are_free() {
    // Segment 2 swings about joint 2 from pointing left-up (abs 3.0 rad)
    // round through pointing down, across segment 0, to abs 5.5 rad.
    let world = |a2: f32| {
        World::new(&model(
            3,
            [8, 8],
            json!({"arm": {"sender": "sender", "lengths": [1.0, 0.3, 1.0], "width": 0.05,
                    "angles": [0.0, 2.0, a2], "limits": [[-4.0, 4.0], [-4.0, 4.0], [-4.0, 4.0]],
                    "gain": 10.0, "decay": 0.0, "change": 1.0, "v_floor": -3.0, "v_ceiling": 3.0}}),
        ))
    };
    let mut w = world(1.0);
    assert!(!end_touches(&w, &[0.0, 2.0, 1.0]) && !end_touches(&w, &[0.0, 2.0, 3.5]));
    let turn = [0.5, 0.5, 0.5, 0.5, 0.625, 0.375];
    assert_eq!(
        w.output_effect(&turn),
        Some(MoveOutcome::Refused(RefuseReason::SelfIntersection {
            segments: [0, 2]
        }))
    );
    assert_eq!(w.arm().unwrap().angles(), &[0.0, 2.0, 1.0]);
    // Control: a smaller turn (to abs 3.3 rad, short of segment 0) is taken.
    assert_eq!(
        w.output_effect(&[0.5, 0.5, 0.5, 0.5, 0.515, 0.485]),
        Some(MoveOutcome::Moved)
    );
}

#[test]
fn the_arm_stays_inside_the_bounds_along_its_path() {
    // The tip passes x = 2.0 at angle 0, outside x1 = 1.9; at +-1.2 rad it
    // is inside. An end-only check would take the swing.
    let mut w = fast_arm(1.2, json!({"bounds": [-3.0, -3.0, 1.9, 1.95]}));
    assert!(!end_touches(&w, &[1.2]) && !end_touches(&w, &[-1.2]));
    assert_eq!(
        w.output_effect(&[0.38, 0.62]),
        Some(MoveOutcome::Refused(RefuseReason::Bounds { segment: 0 }))
    );
    assert_eq!(w.arm().unwrap().angles(), &[1.2]);
    // Control: the same swing in a wider world is taken.
    let mut w = fast_arm(1.2, json!({"bounds": [-3.0, -3.0, 3.0, 3.0]}));
    assert_eq!(w.output_effect(&[0.38, 0.62]), Some(MoveOutcome::Moved));
}

/// xorshift64*: a reproducible stream of numbers in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
}

/// Every contact of the configurations a `samples`-step sampling of the
/// path from `from` to `to` meets (without repeats).
fn contacts_along(
    body: Body,
    from: &[f32],
    to: &[f32],
    around: &Surroundings,
    samples: usize,
) -> Vec<RefuseReason> {
    let mut out = Vec::new();
    for i in 0..=samples {
        let s = i as f32 / samples as f32;
        let a: Vec<f32> = from.iter().zip(to).map(|(x, y)| x + s * (y - x)).collect();
        for c in sweep::contacts(
            &sweep::positions(body.base, body.lengths, &a),
            body.width,
            around,
        ) {
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

#[test]
fn the_sweep_agrees_with_a_dense_sampling_of_the_path() {
    // Random three-joint arms among thin objects, on several seeds. Every
    // contact the sweep reports is new (not there at the start) and real (a
    // sampling of the path meets it); every contact deeper than the sweep's
    // stated resolution that a 10,000-step sampling meets, the sweep finds
    // too; and an end-only check misses some of them.
    let (mut deep, mut path_only) = (0, 0);
    for seed in 1..=4u64 {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ seed);
        for _ in 0..50 {
            let lengths: Vec<f32> = (0..3).map(|_| rng.range(0.3, 1.2)).collect();
            let width = rng.range(0.02, 0.15);
            let objects: Vec<ObjectNow> = (0..3)
                .map(|_| {
                    let disc = rng.next() < 0.5;
                    ObjectNow {
                        shape: if disc {
                            ObjectShape::Disc
                        } else {
                            ObjectShape::Rect
                        },
                        center: [rng.range(-2.5, 2.5), rng.range(-2.5, 2.5)],
                        radius: rng.range(0.005, 0.1),
                        size: [rng.range(0.005, 0.05), rng.range(0.2, 1.0)],
                        velocity: [0.0, 0.0],
                    }
                })
                .collect();
            let around = Surroundings {
                objects: &objects,
                bounds: [-2.8, -2.8, 2.8, 2.8],
            };
            let from: Vec<f32> = (0..3).map(|_| rng.range(-2.0, 2.0)).collect();
            let to: Vec<f32> = from.iter().map(|a| a + rng.range(-1.5, 1.5)).collect();
            let body = Body {
                base: [0.0, 0.0],
                lengths: &lengths,
                width,
            };
            let at = |a: &[f32]| sweep::positions(body.base, &lengths, a);
            let start = sweep::contacts(&at(&from), width, &around);
            let (hit, looks) = sweep::first_new_contact(body, &from, &to, &around);
            assert!(looks <= 4098, "{looks}");
            if let Some(h) = hit {
                assert!(
                    !start.contains(&h),
                    "seed {seed}: {h:?} was there at the start"
                );
                // Slightly wider, so that the sampling cannot step over it.
                let wide = Body {
                    width: width + 0.01,
                    ..body
                };
                assert!(
                    contacts_along(wide, &from, &to, &around, 10_000).contains(&h),
                    "{h:?}"
                );
            }
            // A body thinner by twice the deepest penetration the sweep may
            // step over (and a margin for rounding) touches only where the
            // real one goes deeper than the resolution.
            let reach: f32 = lengths.iter().sum();
            let speed = reach
                * from
                    .iter()
                    .zip(&to)
                    .map(|(a, b)| (b - a).abs())
                    .sum::<f32>();
            let thin = Body {
                width: width - 2.0 * speed * sweep::MIN_STEP - 1e-4,
                ..body
            };
            let deep_new = contacts_along(thin, &from, &to, &around, 10_000)
                .into_iter()
                .any(|c| !start.contains(&c));
            if deep_new {
                assert!(hit.is_some(), "seed {seed}: the sweep missed a contact");
                deep += 1;
                let end = sweep::contacts(&at(&to), width, &around);
                if end.iter().all(|c| start.contains(c)) {
                    path_only += 1;
                }
            }
        }
    }
    assert!(
        deep >= 10,
        "only {deep} colliding cases: the test is too easy"
    );
    assert!(
        path_only >= 2,
        "only {path_only} contacts along the path alone"
    );
}

#[test]
fn any_sender_output_is_safe() {
    let mut w = folding_arm(json!([]));
    let values = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        0.0,
        1.0,
        -1e30,
        1e30,
    ];
    for i in 0..200 {
        let out: Vec<f32> = (0..6)
            .map(|k| values[(i * 7 + k * 3) % values.len()])
            .collect();
        w.output_effect(&out);
        assert!(w
            .arm()
            .unwrap()
            .angles()
            .iter()
            .all(|a| a.is_finite() && a.abs() <= 3.1));
        assert!(w.arm().unwrap().velocities().iter().all(|v| v.is_finite()));
    }
    // NaN on a joint: that joint does not move.
    let before = w.arm().unwrap().angles().to_vec();
    w.output_effect(&[f32::NAN, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN]);
    assert_eq!(w.arm().unwrap().angles(), &before[..]);
    assert_eq!(w.output_effect(&[]), Some(MoveOutcome::Moved));
}

#[test]
fn oscillator_agonist_and_antagonist_are_in_opposite_phase() {
    let m = model(
        3,
        [4, 4],
        json!({"oscillators": [{"area": "osc", "period": 40, "amplitude": 0.8}]}),
    );
    let osc = m.area_index("osc").unwrap();
    let mut w = World::new(&m);
    let mut series = Vec::new();
    for t in 0..80 {
        let inputs = w.input_phase(t);
        assert_eq!(inputs.len(), 1);
        assert_eq!(inputs[0].0, osc);
        let o = inputs[0].1.clone();
        for j in 0..3 {
            // sin(x) and sin(x + pi) cancel: the pair sums to the amplitude.
            assert!((o[2 * j] + o[2 * j + 1] - 0.8).abs() < 1e-5, "t {t}: {o:?}");
        }
        assert!(o.iter().all(|&v| (0.0..=0.8 + 1e-6).contains(&v)));
        series.push(o);
    }
    // Node 0 starts at half amplitude, peaks at t = period / 4.
    assert!((series[0][0] - 0.4).abs() < 1e-6);
    assert!((series[10][0] - 0.8).abs() < 1e-6);
    assert!((series[30][1] - 0.8).abs() < 1e-6);
    // Joint 1 lags joint 0 by a third of the period.
    for t in 0..60 {
        let shifted = series[t][0];
        let lagging = series[(t + 80 - 40 / 3) % 80][2];
        assert!((shifted - lagging).abs() < 0.1, "t {t}");
    }
    assert!(series.iter().any(|o| (o[0] - series[0][0]).abs() > 0.3));
}

#[test]
fn explicit_oscillator_phases_and_schedule() {
    let m = model(
        3,
        [4, 4],
        json!({"oscillators": [{"area": "osc", "period": 8, "phases": [0, 0, 0, 0, 0, 1.5707964],
                                 "schedule": {"start": 2, "every": 3}}]}),
    );
    let mut w = World::new(&m);
    let fired: Vec<u64> = (0..12).filter(|&t| !w.input_phase(t).is_empty()).collect();
    assert_eq!(fired, vec![2, 5, 8, 11]);
    let o = World::new(&m).input_phase(8)[0].1.clone();
    assert!(
        (o[0] - 0.5).abs() < 1e-6 && (o[5] - 1.0).abs() < 1e-6,
        "{o:?}"
    );
}

#[test]
fn objects_bounce_and_stay_inside_the_bounds() {
    let m = model(
        3,
        [4, 4],
        json!({
            "bounds": [-2, -1, 3, 2],
            "objects": [
                {"shape": "disc", "center": [0, 0], "radius": 0.4, "velocity": [0.13, -0.07]},
                {"shape": "rect", "center": [1, 1], "size": [1.0, 0.5], "velocity": [-0.21, 0.17]},
                {"shape": "disc", "center": [0.5, 0.5], "radius": 0.2, "velocity": [0, 0]}
            ]
        }),
    );
    let mut w = World::new(&m);
    let mut flips = [0usize; 2];
    let mut last = w.objects()[0].velocity;
    for t in 0..2000 {
        w.input_phase(t);
        for o in w.objects() {
            let h = o.half_extent();
            assert!(
                o.center[0] - h[0] >= -2.0 - 1e-4 && o.center[0] + h[0] <= 3.0 + 1e-4,
                "t {t}: {o:?}"
            );
            assert!(
                o.center[1] - h[1] >= -1.0 - 1e-4 && o.center[1] + h[1] <= 2.0 + 1e-4,
                "t {t}: {o:?}"
            );
        }
        let v = w.objects()[0].velocity;
        for a in 0..2 {
            if v[a] != last[a] {
                assert_eq!(v[a], -last[a], "a bounce reflects the component");
                flips[a] += 1;
            }
        }
        last = v;
    }
    assert!(flips[0] > 10 && flips[1] > 10, "{flips:?}");
    // Steps taken: one per cycle after cycle 0; the still object stays put.
    assert_eq!(w.objects()[2].center, [0.5, 0.5]);
    let mut w = World::new(&m);
    w.input_phase(0);
    assert_eq!(w.objects()[0].center, [0.0, 0.0]);
    w.input_phase(1);
    assert!((w.objects()[0].center[0] - 0.13).abs() < 1e-6);
}

#[test]
fn world_state_round_trips() {
    let m = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let mut a = World::new(&m);
    let drive = [0.9, 0.1, 0.2, 0.6, 0.5, 0.4];
    for t in 0..50 {
        a.input_phase(t);
        if a.arm_fires(t) {
            a.output_effect(&drive);
        }
    }
    let state = a.state();
    assert!(state.velocities.iter().any(|&v| v != 0.0));
    let text = serde_json::to_string(&state).unwrap();
    let back: WorldState = serde_json::from_str(&text).unwrap();
    assert_eq!(back, state);
    let mut b = World::new(&m);
    assert_ne!(b.state(), state);
    b.try_set_state(&back).unwrap();
    assert_eq!(b.state(), state);
    assert_eq!(b.scene(), a.scene());
    for t in 50..80 {
        let (ia, ib) = (a.input_phase(t), b.input_phase(t));
        assert_eq!(ia, ib);
        if a.arm_fires(t) {
            assert_eq!(a.output_effect(&drive), b.output_effect(&drive));
        }
    }
    assert_eq!(a.state(), b.state());
    // A state of another world is rejected, and set_state never panics.
    let mut wrong = state.clone();
    wrong.angles.pop();
    assert!(b.try_set_state(&wrong).is_err());
    wrong.objects.clear();
    b.set_state(&wrong);
    b.set_state(&WorldState::default());
}

#[test]
fn the_scene_shows_arm_objects_and_view() {
    let m = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let w = World::new(&m);
    let scene = w.scene();
    let joints = w.arm().unwrap().joint_positions();
    assert_eq!(joints.len(), 4);
    assert_eq!(joints[0], [0.0, -2.0]);
    assert_eq!(scene.arm_segments.len(), 3);
    assert_eq!(scene.arm_segments[2][1], joints[3]);
    // Segment 0 at 1.2 rad from +x.
    let [a, b] = scene.arm_segments[0];
    assert!(((b[1] - a[1]).atan2(b[0] - a[0]) - 1.2).abs() < 1e-5);
    assert_eq!(scene.objects.len(), 1);
    assert_eq!(scene.view, Some(([-3.5, -3.5], [7.0, 7.0])));
    assert_eq!(scene.shapes().len(), 4);
}
