//! Colour maps: the thesis' grey scale (high values dark), a perceptual
//! viridis-like map, and a diverging map for signed weights.

pub use crate::model::Colormap;

/// An sRGB colour.
pub type Rgb = [u8; 3];

/// The 9-step viridis ramp (matplotlib's), interpolated linearly.
const VIRIDIS: [Rgb; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// ColorBrewer RdBu (7 classes), from strongly negative (blue) to strongly
/// positive (red).
const RDBU: [Rgb; 7] = [
    [33, 102, 172],
    [103, 169, 207],
    [209, 229, 240],
    [247, 247, 247],
    [253, 219, 199],
    [239, 138, 98],
    [178, 24, 43],
];

/// Colour of a value that is not a number.
pub const NAN_COLOUR: Rgb = [255, 0, 255];

fn ramp(stops: &[Rgb], t: f32) -> Rgb {
    let t = t.clamp(0.0, 1.0) * (stops.len() - 1) as f32;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f32;
    let (a, b) = (stops[i], stops[i + 1]);
    [0, 1, 2].map(|k| (a[k] as f32 + (b[k] as f32 - a[k] as f32) * f).round() as u8)
}

/// Thesis grey: `t = 0` white, `t = 1` black (high values dark).
pub fn grey(t: f32) -> Rgb {
    if t.is_nan() {
        return NAN_COLOUR;
    }
    let g = (255.0 * (1.0 - t.clamp(0.0, 1.0))).round() as u8;
    [g, g, g]
}

/// Perceptual, viridis-like: `t = 0` dark purple, `t = 1` yellow.
pub fn viridis(t: f32) -> Rgb {
    if t.is_nan() {
        return NAN_COLOUR;
    }
    ramp(&VIRIDIS, t)
}

/// Diverging map of a signed value `v` in `[-1, 1]`: negative (inhibitory)
/// blue, zero near-white, positive (excitatory) dark red.
pub fn diverging(v: f32) -> Rgb {
    if v.is_nan() {
        return NAN_COLOUR;
    }
    ramp(&RDBU, 0.5 + 0.5 * v.clamp(-1.0, 1.0))
}

/// The colour of `t` in `[0, 1]` under `map`.
pub fn colour(map: Colormap, t: f32) -> Rgb {
    match map {
        Colormap::Grey => grey(t),
        Colormap::Viridis => viridis(t),
    }
}

/// A 256-entry lookup table of a colour map, for drawing many nodes fast.
#[derive(Clone)]
pub struct Lut {
    rgb: [Rgb; 256],
}

impl Lut {
    pub fn new(map: Colormap) -> Self {
        Lut::from_fn(|t| colour(map, t))
    }

    /// The diverging map over `[-1, 1]`, indexed by `t = (v + 1) / 2`.
    pub fn diverging() -> Self {
        Lut::from_fn(|t| diverging(2.0 * t - 1.0))
    }

    pub fn from_fn(f: impl Fn(f32) -> Rgb) -> Self {
        let mut rgb = [[0u8; 3]; 256];
        for (i, c) in rgb.iter_mut().enumerate() {
            *c = f(i as f32 / 255.0);
        }
        Lut { rgb }
    }

    /// The colour of `t` in `[0, 1]` (clamped; NaN gives [`NAN_COLOUR`]).
    #[inline]
    pub fn get(&self, t: f32) -> Rgb {
        if t.is_nan() {
            return NAN_COLOUR;
        }
        self.rgb[(t.clamp(0.0, 1.0) * 255.0 + 0.5) as usize]
    }
}
