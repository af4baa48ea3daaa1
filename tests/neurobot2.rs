//! The built-in Neurobot II closed loop behaves: over 2000 cycles the arm
//! sways through a good part of its range within its limits, and neither
//! cortex dies out or saturates.

use nsp::engine::cpu::CpuEngine;
use nsp::model::Model;
use nsp::simulation::Simulation;
use nsp::state::Stage;

#[test]
fn the_closed_loop_sways_the_arm_and_keeps_both_cortices_alive() {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let visual = net.area_index("visual").unwrap();
    let motor = net.area_index("motor").unwrap();
    let limits = model.world.arm.as_ref().unwrap().limits.clone();
    let mut sim = Simulation::new(&model, Box::new(CpuEngine::new(net)));
    let cycles = 2000;
    let mut angles = Vec::new();
    let mut means = [Vec::new(), Vec::new()];
    let mut spread = [0.0f32; 2];
    for t in 0..cycles {
        sim.step().unwrap();
        angles.push(sim.world.arm().unwrap().angles().to_vec());
        if t >= cycles / 2 {
            for (k, &a) in [visual, motor].iter().enumerate() {
                let o = sim.engine.read_stage(a, Stage::Output).unwrap();
                let mean = o.iter().sum::<f32>() / o.len() as f32;
                let max = o.iter().cloned().fold(f32::MIN, f32::max);
                let min = o.iter().cloned().fold(f32::MAX, f32::min);
                means[k].push(mean);
                spread[k] = spread[k].max(max - min);
            }
        }
    }
    for (k, name) in ["visual", "motor"].iter().enumerate() {
        let m = means[k].iter().sum::<f32>() / means[k].len() as f32;
        assert!(
            (0.02..=0.9).contains(&m),
            "{name} mean output {m} over the second half"
        );
        assert!(
            spread[k] > 0.1,
            "{name}: every node has nearly the same value"
        );
    }
    for (j, [lo, hi]) in limits.iter().enumerate() {
        let a: Vec<f32> = angles.iter().map(|v| v[j]).collect();
        let (min, max) = a
            .iter()
            .fold((f32::MAX, f32::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(
            min >= lo - 1e-6 && max <= hi + 1e-6,
            "joint {j} left its limits: [{min}, {max}]"
        );
        let coverage = (max - min) / (hi - lo);
        assert!(
            coverage >= 0.4,
            "joint {j} covered only {coverage:.2} of its range"
        );
        // Direction changes of the moves (the arm moves every other cycle).
        let steps: Vec<f32> = a
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| d.abs() > 1e-4)
            .collect();
        let turns = steps.windows(2).filter(|w| w[0] * w[1] < 0.0).count();
        assert!(turns >= 6, "joint {j} does not sway ({turns} turns)");
    }
}
