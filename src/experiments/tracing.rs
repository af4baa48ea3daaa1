//! The `tracing` experiment (thesis Section 5.2.1, Figure 41): the arm
//! turns counter-clockwise in front of the eye and leaves a fading
//! impression on the visual cortex ("temporal tracing").
//!
//! Joint 0 is driven by a constant agonist signal: a 6x1 input area,
//! clamped once to `[1, 0, 0, 0, 0, 0]` with [`crate::engine::Engine::set_output`],
//! feeds the sender area one-to-one, so joint 0's agonist is near 1 and
//! every other node rests (joints 1 and 2 get equal agonist and antagonist
//! and stay put). The retina (32x32) projects with a narrow Gaussian onto
//! the visual cortex (32x32), whose activation keeps `decay = 0.9` of its
//! previous value each cycle: the recurrent term of the activation
//! equation is the feedback that holds the impression.
//!
//! `trace_half_life` (cycles; see [`probe_half_lives`]): for every visual
//! node whose retinal cell the arm covered (coverage >= 0.5) and then left
//! (coverage back to 0, staying 0 for at least [`HOLD`] cycles), the cycles
//! from the first uncovered cycle `t0` until its activation is at most
//! half its activation at `t0` (baseline 0: with no input the activation
//! decays to 0); the report gives the median over those nodes. The same
//! run without the recurrent term (`decay = 0`) is the control.

use super::bubbles::image_grid;
use super::metrics;
use super::node::round_to;
use super::{ExperimentError, ExperimentOptions};
use crate::model::{Model, NodeShape};
use crate::render::{self, frame::environment_frame_styled, FrameStyle, LazyGif, PanelImage};
use crate::simulation::Simulation;
use crate::state::Stage;
use serde_json::json;

/// The model: drive -> sender (one-to-one, gain 8), arm (3 joints, joint 0
/// unlimited, v_ceiling 0.05 rad per cycle), eye -> retina 32x32 ->
/// visual 32x32 (Gaussian range 3, sigma 1.2, weighted growth), visual
/// decay 0.9.
pub const MODEL_JSON: &str = include_str!("../../assets/experiments/tracing.json");

/// Cycles a probe's cell must stay uncovered after the arm left it.
pub const HOLD: usize = 40;

/// The half-lives (cycles) of the probes of a run: `retina[t][i]` the
/// retinal coverage and `act[t][i]` the visual activation of node `i` after
/// cycle `t`. A probe is a node whose coverage reached 0.5 and then fell to
/// exactly 0 at some cycle `t0` (the arm left), staying 0 for [`HOLD`]
/// cycles; its half-life is the smallest `d >= 1` with
/// `act[t0 + d] <= act[t0] / 2`. Each node counts once per pass. Probes
/// whose activation at `t0` is not positive or that do not halve within
/// [`HOLD`] cycles are counted in the second value.
pub fn probe_half_lives(retina: &[Vec<f32>], act: &[Vec<f32>]) -> (Vec<usize>, usize) {
    let cycles = retina.len().min(act.len());
    let nodes = retina.first().map_or(0, |r| r.len());
    let mut out = Vec::new();
    let mut failed = 0;
    for i in 0..nodes {
        let mut covered = false;
        let mut t = 0;
        while t < cycles {
            let c = retina[t][i];
            if c >= 0.5 {
                covered = true;
            } else if covered && c == 0.0 {
                covered = false;
                let t0 = t;
                if t0 + HOLD >= cycles {
                    break;
                }
                if (t0..=t0 + HOLD).all(|s| retina[s][i] == 0.0) {
                    let trace: Vec<f64> = (t0..=t0 + HOLD).map(|s| act[s][i] as f64).collect();
                    match metrics::half_life(&trace, 0, 0.0) {
                        Some(h) => out.push(h),
                        None => failed += 1,
                    }
                }
            }
            t += 1;
        }
    }
    (out, failed)
}

/// Median, quartiles and mean of a sample of half-lives.
fn stats(h: &[usize]) -> serde_json::Value {
    if h.is_empty() {
        return json!(null);
    }
    let mut s = h.to_vec();
    s.sort_unstable();
    let q = |f: f64| s[((s.len() - 1) as f64 * f).round() as usize];
    json!({
        "median": q(0.5),
        "quartiles": [q(0.25), q(0.75)],
        "min": s[0],
        "max": s[s.len() - 1],
        "mean": round_to(s.iter().sum::<usize>() as f64 / s.len() as f64, 3),
        "probes": s.len(),
    })
}

/// What one run recorded.
struct Recorded {
    retina: Vec<Vec<f32>>,
    act: Vec<Vec<f32>>,
    angles: Vec<f32>,
    engine: String,
}

/// Runs the model for `cycles`, recording retina output and visual
/// activation every cycle; `frames` draws environment frames at the given
/// cycles, `gif` writes a flip-book every `n` cycles.
fn simulate(
    model: &Model,
    opts: &ExperimentOptions,
    cycles: u64,
    frames: &[u64],
    gif: Option<(&std::path::Path, u64)>,
    act_range: f32,
) -> Result<(Recorded, Vec<image::RgbaImage>), ExperimentError> {
    let net = crate::growth::grow(model).map_err(ExperimentError::failed)?;
    let idx = |name: &str| {
        model
            .area_index(name)
            .ok_or_else(|| ExperimentError::Failed(format!("the tracing model has no area {name}")))
    };
    let (drive, retina, visual) = (idx("drive")?, idx("retina")?, idx("visual")?);
    let (rw, rh) = (model.areas[retina].width(), model.areas[retina].height());
    let (vw, vh) = (model.areas[visual].width(), model.areas[visual].height());
    let (engine, note) =
        crate::engine::select(opts.backend, net).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(model, engine);
    // The constant agonist signal for joint 0.
    let mut signal = vec![0.0f32; model.areas[drive].nodes()];
    signal[0] = 1.0;
    sim.engine
        .set_output(drive, &signal)
        .map_err(ExperimentError::failed)?;
    let style = FrameStyle {
        shape: NodeShape::Square,
        ..FrameStyle::from_draw(&model.draw)
    }
    .with_title("tracing");
    let mut rec = Recorded {
        retina: Vec::new(),
        act: Vec::new(),
        angles: Vec::new(),
        engine: note,
    };
    let mut images = Vec::new();
    let mut writer = gif.map(|(path, _)| LazyGif::new(path, 80));
    for _ in 0..cycles {
        sim.step().map_err(ExperimentError::failed)?;
        let t = sim.cycle - 1;
        let r = sim
            .engine
            .read_stage(retina, Stage::Output)
            .map_err(ExperimentError::failed)?;
        let a = sim
            .engine
            .read_stage(visual, Stage::Activation)
            .map_err(ExperimentError::failed)?;
        let want_frame = frames.contains(&t);
        // The flip-book covers one revolution (2 pi / 0.05 rad per cycle).
        let want_gif = gif.is_some_and(|(_, every)| t.is_multiple_of(every) && t < 130);
        if want_frame || want_gif {
            let panels = [
                PanelImage::new("retina", Stage::Output, rw, rh, r.clone())
                    .with_range(Some([0.0, 1.0])),
                PanelImage::new("visual", Stage::Activation, vw, vh, a.clone())
                    .with_range(Some([0.0, act_range])),
            ];
            let img = environment_frame_styled(&sim.world.scene(), &panels, t, &style);
            if let (true, Some(w)) = (want_gif, &mut writer) {
                w.push(&img).map_err(ExperimentError::failed)?;
            }
            if want_frame {
                images.push(img);
            }
        }
        rec.retina.push(r);
        rec.act.push(a);
        rec.angles
            .push(sim.world.arm().map_or(0.0, |arm| arm.angles()[0]));
    }
    if let Some(w) = writer {
        w.finish().map_err(ExperimentError::failed)?;
    }
    Ok((rec, images))
}

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    let model = Model::from_json(MODEL_JSON).map_err(ExperimentError::failed)?;
    let cycles: u64 = if opts.quick { 160 } else { model.cycles };
    let visual = model
        .area_index("visual")
        .ok_or_else(|| ExperimentError::Failed("the tracing model has no area visual".into()))?;
    let decay = model.areas[visual].neuron.apply(&model.neuron).decay;

    // Four sequential frames as in Figure 41, after the arm is up to speed.
    let first = if opts.quick { 60 } else { 90 };
    let frame_cycles: Vec<u64> = (0..4).map(|k| first + 6 * k).collect();
    let gif_every = if opts.quick { 8 } else { 2 };
    let gif_path = opts.out.join("tracing.gif");
    let act_range = 1.0;
    let (rec, frames) = simulate(
        &model,
        opts,
        cycles,
        &frame_cycles,
        Some((&gif_path, gif_every)),
        act_range,
    )?;
    let (lives, failed) = probe_half_lives(&rec.retina, &rec.act);
    let median = stats(&lives)["median"].as_u64();

    // Control: the same run without the recurrent term.
    let mut control = model.clone();
    control.areas[visual].neuron.decay = Some(0.0);
    let (ctl, _) = simulate(&control, opts, cycles, &[], None, act_range)?;
    let (ctl_lives, ctl_failed) = probe_half_lives(&ctl.retina, &ctl.act);

    // Angular speed of joint 0 over the second half of the run.
    let n = rec.angles.len();
    let speed = if n >= 4 {
        (rec.angles[n - 1] - rec.angles[n / 2]) as f64 / (n - 1 - n / 2) as f64
    } else {
        0.0
    };
    let peak_act = rec
        .act
        .iter()
        .filter_map(|a| metrics::finite_max(a))
        .fold(0.0f32, f32::max);

    let mut figures = Vec::new();
    if !frames.is_empty() {
        let grid = image_grid(
            &[(
                Some(format!(
                    "Four sequential frames (cycles {}): the arm turns counter-clockwise; the visual activation fades behind it",
                    frame_cycles
                        .iter()
                        .map(|c| c.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
                frames[..2].to_vec(),
            ), (None, frames[2..].to_vec())],
            6,
        );
        render::save_png(&grid, &opts.out.join("tracing_frames.png"))
            .map_err(ExperimentError::failed)?;
        figures.push("tracing_frames.png".to_string());
        for (k, f) in frames.iter().enumerate() {
            let name = format!("tracing_frame_{}.png", frame_cycles[k]);
            render::save_png(f, &opts.out.join(&name)).map_err(ExperimentError::failed)?;
            figures.push(name);
        }
    }
    figures.push("tracing.gif".into());

    // One probe's trace for the plot: the node whose half-life is the median.
    let pure_decay = if decay > 0.0 && decay < 1.0 {
        Some(round_to((0.5f64).ln() / (decay as f64).ln(), 3))
    } else {
        None
    };
    Ok(json!({
        "experiment": "tracing",
        "thesis": "Section 5.2.1, Figure 41",
        "cycles": cycles,
        "engine": rec.engine,
        "trace_half_life": median,
        "trace_half_life_stats": stats(&lives),
        "probes_not_halving": failed,
        "trace_half_life_definition": format!(
            "median over visual nodes whose retinal cell the arm covered (>= 0.5) and then left (coverage 0 for \
             at least {HOLD} cycles from the first uncovered cycle t0) of the smallest d >= 1 with \
             activation(t0 + d) <= activation(t0) / 2"
        ),
        "visual_decay": decay,
        "pure_decay_half_life": pure_decay,
        "control_no_feedback": {
            "visual_decay": 0.0,
            "trace_half_life": stats(&ctl_lives)["median"].as_u64(),
            "trace_half_life_stats": stats(&ctl_lives),
            "probes_not_halving": ctl_failed,
        },
        "arm": {
            "joint0_speed_rad_per_cycle": round_to(speed, 5),
            "revolutions": round_to(
                (rec.angles.last().copied().unwrap_or(0.0) as f64) / (2.0 * std::f64::consts::PI),
                3
            ),
            "direction": if speed > 0.0 { "counter-clockwise" } else { "clockwise or still" },
        },
        "peak_activation": round_to(peak_act as f64, 4),
        "frame_cycles": frame_cycles,
        "figures": figures,
    }))
}
