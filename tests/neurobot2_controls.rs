//! The neurobot2 controls (issue 12): learning both ways, the readout of
//! joint angles from the visual output, and visual control of the arm
//! once the oscillator is off.

use nsp::engine::Backend;
use nsp::experiments::neurobot2::controls::{self, Variant};
use nsp::experiments::ExperimentOptions;

/// A diagnostic, not a check: `NB2_DIAG='{"seeds":[1],"names":["N10"],
/// "variants":[...]}' cargo test --release --test neurobot2_controls -- --ignored diagnose
/// --nocapture` prints each variant's full controls as JSON.
#[test]
#[ignore]
fn diagnose() {
    let spec: serde_json::Value =
        serde_json::from_str(&std::env::var("NB2_DIAG").unwrap_or_default()).unwrap();
    let quick = spec["quick"].as_bool().unwrap_or(false);
    let mut o = ExperimentOptions::new(std::env::temp_dir(), Backend::Cpu);
    o.quick = quick;
    o.quiet = true;
    // Variants as JSON objects, or by their names in docs/experiments.md.
    let named = Variant::CANDIDATES
        .iter()
        .chain(&Variant::GENTLE)
        .chain(&Variant::THRESHOLDED)
        .chain(&Variant::HIGHER_THRESHOLDS);
    let mut variants: Vec<(String, Variant)> = named
        .filter(|(n, _)| {
            spec["names"]
                .as_array()
                .is_some_and(|a| a.contains(&(*n).into()))
        })
        .map(|(n, v)| (n.to_string(), *v))
        .collect();
    for v in spec["variants"].as_array().into_iter().flatten() {
        variants.push(("-".into(), serde_json::from_value(v.clone()).unwrap()));
    }
    for s in spec["seeds"].as_array().unwrap() {
        for (name, v) in &variants {
            let t = std::time::Instant::now();
            let c = controls::run_controls(&o, s.as_u64().unwrap(), v).unwrap();
            println!(
                "DIAG {name} seed {s} {:.0}s {}",
                t.elapsed().as_secs_f64(),
                serde_json::to_string(&c).unwrap()
            );
        }
    }
}

fn options(quick: bool) -> ExperimentOptions {
    let mut o = ExperimentOptions::new(std::env::temp_dir(), Backend::Cpu);
    o.quick = quick;
    o.quiet = true;
    o
}

/// The chosen variant on a seed that neither chose it (1-3) nor is a
/// default seed (1991-1995), at full length: the three marks that
/// docs/experiments.md says it meets hold.
#[test]
fn chosen_variant_learns_both_ways_and_reads_out_posture() {
    let c = controls::run_controls(&options(false), 7, &Variant::CHOSEN).unwrap();
    assert_eq!(c.train_cycles, controls::TRAIN);
    assert!(c.weights_above_095_at_20k < 0.5, "{c:?}");
    assert!(c.negative_change_fraction >= 0.1, "{c:?}");
    assert!(c.readout_r2 >= 0.8, "{c:?}");
    assert!(c.readout_r2_shuffled <= 0.1, "{c:?}");
    // The claim that is not met, stated as measured: once the oscillator
    // is off the sender varies far less than with it.
    assert!(!c.moves_under_visual_control, "{c:?}");
}

/// The quick controls: without learning no weight moves and no change is
/// negative; with the chosen rule a tenth or more of the changes are.
#[test]
fn no_learning_is_the_comparison() {
    let o = options(true);
    let learn = controls::run_controls(&o, 11, &Variant::CHOSEN).unwrap();
    let fixed = controls::run_controls(&o, 11, &Variant::CHOSEN.no_learning()).unwrap();
    assert_eq!(fixed.weight_changes, 0);
    assert_eq!(fixed.negative_change_fraction, 0.0);
    assert_eq!(fixed.mean_weight_initial, fixed.mean_weight_final);
    assert!(learn.weight_changes > 0);
    assert!(learn.negative_change_fraction >= 0.1, "{learn:?}");
    // The chosen model differs from the built-in one only in the rule of
    // r2vc / vc2mc and in the disc standing still.
    let m = controls::control_model(11, &Variant::CHOSEN).unwrap();
    let b = nsp::Model::load(None).unwrap();
    assert!(m.world.objects.iter().all(|o| o.velocity == [0.0, 0.0]));
    assert!(b.world.objects.iter().any(|o| o.velocity != [0.0, 0.0]));
    for l in m
        .links
        .iter()
        .filter(|l| l.name == "r2vc" || l.name == "vc2mc")
    {
        assert_eq!(
            l.classes[0].learn.as_ref().unwrap().rule,
            [1.0, -1.0, -1.0, 0.0]
        );
    }
}

/// The visual-control criterion fails a creeping arm and an arm that moves
/// as much with vc2mc cut, and passes an arm that keeps moving.
#[test]
fn visual_control_criterion_catches_a_creeping_arm() {
    use controls::moves_under_visual_control as moves;
    assert!(moves(0.1, 0.08, 2.0, 0.01));
    assert!(!moves(0.1, 0.003, 2.0, 0.01)); // the sender barely varies
    assert!(!moves(0.1, 0.08, 2.0, 1.5)); // as much motion without vision
    assert!(!moves(0.1, 0.08, 0.0, 0.0)); // a still arm
}

/// The folds' extrapolation share and the gapped readout: a ramp target
/// lies outside the training range in the last fold, and a periodic
/// feature cannot read it out; a periodic target can.
#[test]
fn readout_folds_flag_extrapolation() {
    use nsp::experiments::neurobot2::readout::{cross_validated_r2, folds};
    let n = 1000;
    let x: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let p = 2.0 * std::f64::consts::PI * i as f64 / 100.0;
            vec![p.sin(), p.cos()]
        })
        .collect();
    let periodic: Vec<f64> = x.iter().map(|r| 0.3 * r[0] - r[1]).collect();
    assert!(cross_validated_r2(&x, &periodic) > 0.99);
    assert!(folds(&x, &periodic).iter().all(|f| f.outside == 0.0));
    let ramp: Vec<f64> = (0..n).map(|i| i as f64).collect();
    assert!(cross_validated_r2(&x, &ramp) < 0.1);
    let f = folds(&x, &ramp);
    assert_eq!(f.last().unwrap().outside, 1.0);
    assert_eq!(f.first().unwrap().outside, 1.0);
}

/// The second search's candidates change the model as docs/experiments.md
/// says: N1 gives vc2mc the thesis' rule at theta_post 0.25 and a delay of
/// a quarter period, r2vc keeps V1's rule; N0 is V1 with no delay.
#[test]
fn candidates_are_the_documented_model_edits() {
    let class = |m: &nsp::Model, link: &str| {
        m.links.iter().find(|l| l.name == link).unwrap().classes[0].clone()
    };
    let n1 = controls::control_model(5, &Variant::N1).unwrap();
    let vc = class(&n1, "vc2mc");
    assert_eq!(vc.delay, 50);
    let learn = vc.learn.unwrap();
    assert_eq!(learn.rule, [1.0, -1.0, 0.0, 0.0]);
    assert_eq!(learn.theta_post, 0.25);
    assert_eq!(
        class(&n1, "r2vc").learn.unwrap().rule,
        [1.0, -1.0, -1.0, 0.0]
    );
    let n0 = controls::control_model(5, &Variant::CANDIDATES[0].1).unwrap();
    assert_eq!(class(&n0, "vc2mc").delay, 0);
    assert_eq!(Variant::CANDIDATES[0].1, Variant::CHOSEN);
    // The no-learning comparison keeps the delay (only learning differs).
    let fixed = controls::control_model(5, &Variant::N1.no_learning()).unwrap();
    assert_eq!(class(&fixed, "vc2mc").delay, 50);
    assert!(class(&fixed, "vc2mc").learn.is_none());
    // The probe's knob makes vc2mc full and touches no other link.
    let link =
        |m: &nsp::Model, name: &str| m.links.iter().find(|l| l.name == name).unwrap().clone();
    let full = Variant {
        vc2mc_full: true,
        ..Variant::N1
    };
    let probe = controls::control_model(5, &full).unwrap();
    assert_eq!(
        link(&probe, "vc2mc").connectivity,
        nsp::model::Connectivity::Full { probability: 1.0 }
    );
    assert_ne!(
        link(&n1, "vc2mc").connectivity,
        link(&probe, "vc2mc").connectivity
    );
    for l in probe.links.iter().filter(|l| l.name != "vc2mc") {
        assert_eq!(
            l.connectivity,
            link(&n1, &l.name).connectivity,
            "{}",
            l.name
        );
    }
    // The covariance probe's theta_pre is vc2mc's alone; r2vc keeps 0.1.
    let covariance = Variant {
        vc2mc_theta_pre: Some(0.15),
        ..Variant::N1
    };
    let probe = controls::control_model(5, &covariance).unwrap();
    let theta_pre = |m: &nsp::Model, name: &str| class(m, name).learn.as_ref().unwrap().theta_pre;
    assert_eq!(theta_pre(&probe, "vc2mc"), 0.15);
    assert_eq!(theta_pre(&probe, "r2vc"), theta_pre(&n1, "r2vc"));
    assert_eq!(theta_pre(&n1, "vc2mc"), theta_pre(&n1, "r2vc"));
}

/// The oscillator's share recomputed here from the grown weights and
/// priorities; the same function fed the classes the other way round
/// gives another number (the check catches a swapped input).
#[test]
fn share_of_oscillator_is_the_fan_in_ratio() {
    let m = controls::control_model(5, &Variant::N2).unwrap();
    let net = nsp::growth::grow(&m).unwrap();
    let k = |n: &str| net.classes.iter().position(|c| c.name == n).unwrap();
    let (vc, osc) = (k("vc2mc.exc"), k("osc2mc.exc"));
    let f = |i: usize| {
        let c = &net.classes[i];
        c.priority as f64 * c.csr.weights.iter().map(|&w| w as f64).sum::<f64>()
    };
    let want = (f(vc) + f(osc)) / f(vc);
    let got = controls::share_of_oscillator(&net, vc, osc);
    assert!((got - want).abs() < 1e-12 * want, "{got} {want}");
    assert!(got > 1.0);
    let swapped = controls::share_of_oscillator(&net, osc, vc);
    assert!((swapped - want).abs() > 0.1, "{swapped} {want}");
}

/// The third search's candidates edit the knobs docs/experiments.md names
/// (the arm's gain, the oscillator's amplitude, osc2mc's priority) and
/// nothing else of N1; the other links keep their priorities.
#[test]
fn gentle_candidates_are_the_documented_model_edits() {
    let n1 = controls::control_model(5, &Variant::N1).unwrap();
    let by_name = |name: &str| {
        Variant::GENTLE
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| controls::control_model(5, v).unwrap())
            .unwrap()
    };
    let priority = |m: &nsp::Model, link: &str| {
        m.links.iter().find(|l| l.name == link).unwrap().classes[0].priority
    };
    let n11 = by_name("N11");
    assert_eq!(n11.world.arm.as_ref().unwrap().gain, 0.05);
    assert_eq!(n1.world.arm.as_ref().unwrap().gain, 0.2);
    assert_eq!(n11.world.oscillators[0].amplitude, 1.0);
    let n13 = by_name("N13");
    assert_eq!(n13.world.oscillators[0].amplitude, 0.5);
    assert_eq!(n1.world.oscillators[0].amplitude, 1.0);
    let n17 = by_name("N17");
    assert_eq!(priority(&n17, "osc2mc"), 5.0);
    assert_eq!(priority(&n1, "osc2mc"), 20.0);
    for link in ["r2vc", "vc2mc", "mc2vc", "mc2as"] {
        assert_eq!(priority(&n17, link), priority(&n1, link), "{link}");
    }
    let delay =
        |m: &nsp::Model| m.links.iter().find(|l| l.name == "vc2mc").unwrap().classes[0].delay;
    assert_eq!(delay(&by_name("N20")), 100);
    assert_eq!(delay(&by_name("N21")), 0);
    assert_eq!(delay(&n11), 50);
}

/// A knob out of range is refused with its JSON path, from a variant as
/// from a model file.
#[test]
fn out_of_range_knobs_are_refused_with_their_path() {
    let loud = Variant {
        oscillator_amplitude: Some(1.5),
        ..Variant::N1
    };
    let e = controls::control_model(5, &loud).unwrap_err().to_string();
    assert!(e.contains("world.oscillators[0].amplitude"), "{e}");
    let b = nsp::Model::load(None).unwrap();
    let e = b
        .with_path("world.arm.gain", serde_json::json!(-0.1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("world.arm.gain"), "{e}");
    assert!(b
        .with_path("world.arm.gain", serde_json::json!(0.05))
        .is_ok());
}

/// The limit shares count a joint at either limit and not one inside.
#[test]
fn limit_shares_count_joints_at_their_limits() {
    let limits = [[0.0, 1.0], [-1.0, 1.0]];
    let angles = vec![vec![0.0, 0.5], vec![0.5, 0.995], vec![0.5, 0.0]];
    let shares = controls::limit_shares(&angles, &[0, 1, 2], &limits);
    assert_eq!(shares.len(), 2);
    assert!((shares[0] - 1.0 / 3.0).abs() < 1e-12, "{shares:?}");
    assert!((shares[1] - 1.0 / 3.0).abs() < 1e-12, "{shares:?}");
    assert_eq!(
        controls::limit_shares(&angles, &[2], &limits),
        vec![0.0, 0.0]
    );
}
