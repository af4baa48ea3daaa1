//! The CPU reference engine against hand-computed cycles of equations.md.

use nsp::csr::Csr;
use nsp::engine::cpu::CpuEngine;
use nsp::engine::Engine;
use nsp::equations::sigmoid;
use nsp::model::{AreaKind, Learn, NeuronParams, Sign};
use nsp::network::{ClassNet, Network};
use nsp::schedule::Schedule;
use nsp::state::Stage;

mod common;

use common::area;

fn class(name: &str, from: usize, to: usize, sign: Sign, scale: f32, csr: Csr) -> ClassNet {
    ClassNet {
        name: name.into(),
        link: 0,
        class: 0,
        from,
        to,
        sign,
        threshold: 0.1,
        priority: 1.0,
        scale,
        learn: None,
        csr,
        learning: true,
        delay: 0,
        subnode: None,
    }
}

/// input (2 nodes) -> a (2 nodes) excitatory, a -> b (1 node) inhibitory,
/// b -> a excitatory.
fn small_net(schedule_a: Schedule) -> Network {
    let p = NeuronParams {
        decay: 0.5,
        ..NeuronParams::default()
    };
    Network {
        seed: 7,
        areas: vec![
            area(
                "input",
                2,
                1,
                AreaKind::Input,
                Schedule::every_cycle(),
                p.clone(),
            ),
            area("a", 2, 1, AreaKind::Cortical, schedule_a, p.clone()),
            area("b", 1, 1, AreaKind::Cortical, Schedule::every_cycle(), p),
        ],
        classes: vec![
            class(
                "in.exc",
                0,
                1,
                Sign::Excitatory,
                2.0,
                Csr::from_rows(2, &[vec![(0, 0.5), (1, 1.0)], vec![(1, 0.25)]]),
            ),
            class(
                "ab.inh",
                1,
                2,
                Sign::Inhibitory,
                3.0,
                Csr::from_rows(2, &[vec![(0, 1.0), (1, 1.0)]]),
            ),
            class(
                "ba.exc",
                2,
                1,
                Sign::Excitatory,
                1.0,
                Csr::from_rows(1, &[vec![(0, 0.8)], vec![]]),
            ),
        ],
    }
}

fn thr(c: f32, o: f32) -> f32 {
    if o > 0.1 {
        c * (o - 0.1)
    } else {
        0.0
    }
}

#[test]
fn one_cycle_matches_the_equations_by_hand() {
    let mut e = CpuEngine::new(small_net(Schedule::every_cycle()));
    let o0 = sigmoid(0.0, 0.3, 0.1);
    assert_eq!(e.read_stage(1, Stage::Output).unwrap(), vec![o0, o0]);
    assert_eq!(e.read_stage(0, Stage::Output).unwrap(), vec![0.0, 0.0]);
    e.set_output(0, &[0.9, 0.6]).unwrap();
    e.step(0).unwrap();
    // Area a, node 0: A = 2 * (0.5*0.8 + 1.0*0.5) + 1 * 0.8*(o0 - 0.1) [o0 > 0.1?]
    let a0 = 2.0 * (thr(0.5, 0.9) + thr(1.0, 0.6)) + thr(0.8, o0);
    let a1 = 2.0 * thr(0.25, 0.6);
    let gate = sigmoid(0.0, 0.0, -2.0); // no inhibition into a
    let net = e.read_stage(1, Stage::NetInput).unwrap();
    assert!(
        (net[0] - a0).abs() < 1e-6 && (net[1] - a1).abs() < 1e-6,
        "{net:?}"
    );
    let act = e.read_stage(1, Stage::Activation).unwrap();
    assert!((act[0] - a0 * gate).abs() < 1e-6);
    let out = e.read_stage(1, Stage::Output).unwrap();
    assert!((out[0] - sigmoid(a0 * gate, 0.3, 0.1)).abs() < 1e-6);
    let avg = e.read_stage(1, Stage::Average).unwrap();
    assert!((avg[0] - 0.2 * a0 * gate).abs() < 1e-6);
    // Area b reads a's outputs from the snapshot (o0), not the new ones.
    let inh = e.read_stage(2, Stage::Inhibition).unwrap();
    let i_b = 3.0 * (thr(1.0, o0) + thr(1.0, o0));
    assert!((inh[0] - i_b).abs() < 1e-6, "{inh:?} vs {i_b}");
    let act_b = e.read_stage(2, Stage::Activation).unwrap();
    assert_eq!(act_b[0], 0.0, "b has no excitatory input");
    // Cycle 1: decay keeps half of the previous activation.
    e.step(1).unwrap();
    let act1 = e.read_stage(1, Stage::Activation).unwrap();
    let a1_next = 2.0 * thr(0.25, 0.6) * gate + 0.5 * act[1];
    assert!((act1[1] - a1_next).abs() < 1e-6, "{} vs {a1_next}", act1[1]);
}

#[test]
fn an_area_off_its_schedule_keeps_its_state() {
    let mut e = CpuEngine::new(small_net(Schedule::new(1, 3, None)));
    e.set_output(0, &[1.0, 1.0]).unwrap();
    let mut history = Vec::new();
    for t in 0..8 {
        e.step(t).unwrap();
        history.push(e.read_stage(1, Stage::Activation).unwrap());
    }
    assert_eq!(history[0], vec![0.0, 0.0], "not updated before start");
    assert_ne!(history[1], history[0], "updated at start");
    assert_eq!(history[2], history[1]);
    assert_eq!(history[3], history[1]);
    assert_ne!(history[4], history[3], "updated at start + every");
}

#[test]
fn learning_uses_the_updated_average_and_the_snapshot() {
    let mut net = small_net(Schedule::every_cycle());
    net.classes[0].learn = Some(Learn {
        schedule: Schedule::every_cycle(),
        rate: 0.1,
        theta_post: 0.04,
        theta_pre: 0.1,
        rule: [1.0, -1.0, 0.0, 0.0],
    });
    let mut e = CpuEngine::new(net);
    e.set_output(0, &[0.9, 0.05]).unwrap();
    let before = e.read_weights(0).unwrap();
    e.step(0).unwrap();
    let after = e.read_weights(0).unwrap();
    let post = e.read_stage(1, Stage::Average).unwrap();
    let l = nsp::equations::LearnParams {
        rate: 0.1,
        theta_post: 0.04,
        theta_pre: 0.1,
        rule: [1.0, -1.0, 0.0, 0.0],
    };
    // Row 0 links: (col 0, 0.5), (col 1, 1.0); row 1: (col 1, 0.25).
    let expect = [
        nsp::equations::learn_weight(&l, before[0], post[0], 0.9),
        nsp::equations::learn_weight(&l, before[1], post[0], 0.05),
        nsp::equations::learn_weight(&l, before[2], post[1], 0.05),
    ];
    assert_eq!(after, expect);
    assert!(after[0] > before[0], "pre and post above: strengthened");
    assert_eq!(after[1], before[1], "pre below: unchanged");
}

#[test]
fn state_round_trips_and_runs_are_deterministic() {
    let mut net = small_net(Schedule::every_cycle());
    net.areas[1].neuron.noise.sd = 0.1;
    let run = |n: &Network| {
        let mut e = CpuEngine::new(n.clone());
        e.set_output(0, &[0.7, 0.4]).unwrap();
        for t in 0..20 {
            e.step(t).unwrap();
        }
        e.state().unwrap()
    };
    let s1 = run(&net);
    assert_eq!(
        s1,
        run(&net),
        "same network and seed: same state bit for bit"
    );
    let mut other = net.clone();
    other.seed = 8;
    assert_ne!(s1, run(&other), "the seed changes the noise");
    let mut e = CpuEngine::new(net.clone());
    e.set_state(&s1).unwrap();
    assert_eq!(e.state().unwrap(), s1);
    let mut bad = s1.clone();
    bad.areas[1].output.pop();
    assert!(
        e.set_state(&bad).is_err(),
        "a state of the wrong shape is refused"
    );
}
