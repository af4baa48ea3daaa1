//! The environment frame (thesis Figure 20): the world view (bounds, arm,
//! objects, the eye's dashed view rectangle) beside one density plot per
//! panel (the retina, each area's chosen stage), under a header with the
//! model name and the cycle number. The frame's size depends only on the
//! panels' sheet sizes and names, so every frame of a run has the same size.

use super::colormap::{Colormap, Lut, Rgb};
use super::density::{
    density_layout, draw_density, DensityStyle, ValueRange, LABEL_PX, PAD, PANEL_BG, TEXT_COLOUR,
};
use super::raster::{canvas, capsule, dashed_rect, disc, fill_rect, rect_outline, PxRect};
use super::text::{draw_text, line_height, text_width};
use crate::model::{Draw, NodeShape, ObjectShape};
use crate::state::Stage;
use crate::world::Scene;
use image::RgbaImage;

/// Background between panels.
pub const FRAME_BG: Rgb = [200, 202, 208];
/// Background of the world view.
pub const WORLD_BG: Rgb = [255, 255, 255];
/// Outline of the world bounds.
pub const BOUNDS_COLOUR: Rgb = [150, 150, 150];
/// The arm's segments.
pub const ARM_COLOUR: Rgb = [40, 70, 160];
/// The arm's joints (and its base).
pub const JOINT_COLOUR: Rgb = [200, 60, 40];
/// Objects in the world.
pub const OBJECT_COLOUR: Rgb = [60, 150, 90];
/// The eye's view rectangle (dashed).
pub const VIEW_COLOUR: Rgb = [210, 40, 40];
/// Gap between panels.
pub const GAP: u32 = 6;
/// Pixel size of the header text.
pub const HEADER_PX: f32 = 14.0;

/// One panel of a frame: an area's stage.
#[derive(Clone, Debug, PartialEq)]
pub struct PanelImage {
    /// Area name.
    pub name: String,
    pub stage: Stage,
    /// Sheet size in nodes.
    pub width: usize,
    pub height: usize,
    /// `width * height` values, row-major, row 0 at the top.
    pub values: Vec<f32>,
    /// Fixed `[lo, hi]` colour range; `None`: the frame's own range.
    pub range: Option<[f32; 2]>,
}

impl PanelImage {
    pub fn new(
        name: impl Into<String>,
        stage: Stage,
        width: usize,
        height: usize,
        values: Vec<f32>,
    ) -> Self {
        PanelImage {
            name: name.into(),
            stage,
            width,
            height,
            values,
            range: None,
        }
    }

    pub fn with_range(mut self, range: Option<[f32; 2]>) -> Self {
        self.range = range;
        self
    }

    /// The density style this panel is drawn with.
    pub fn density_style(&self, style: &FrameStyle) -> DensityStyle {
        DensityStyle {
            shape: style.shape,
            colormap: style.colormap,
            range: ValueRange::from(self.range),
            label: Some(super::density::stage_label(&self.name, self.stage)),
            cell: None,
        }
    }
}

/// How frames look.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameStyle {
    pub shape: NodeShape,
    pub colormap: Colormap,
    /// Header text before the cycle number (e.g. the model name).
    pub title: Option<String>,
    /// Side of the world view in pixels.
    pub world_px: u32,
}

impl Default for FrameStyle {
    fn default() -> Self {
        FrameStyle {
            shape: NodeShape::Circle,
            colormap: Colormap::Grey,
            title: None,
            world_px: 300,
        }
    }
}

impl FrameStyle {
    /// The style a model's `draw` section asks for.
    pub fn from_draw(draw: &Draw) -> Self {
        FrameStyle {
            shape: draw.shape,
            colormap: draw.colormap,
            ..FrameStyle::default()
        }
    }

    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = Some(title.into());
        self
    }
}

/// Where things are in a frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameLayout {
    pub width: u32,
    pub height: u32,
    pub header_h: u32,
    /// The world panel (label strip and view).
    pub world: PxRect,
    /// The world view inside it.
    pub world_view: PxRect,
    /// One rectangle per panel, in order.
    pub panels: Vec<PxRect>,
}

/// The layout of a frame: the world panel on the left, the panels flowing
/// in rows to its right.
pub fn frame_layout(panels: &[PanelImage], style: &FrameStyle) -> FrameLayout {
    let header_h = PAD + line_height(HEADER_PX) + PAD;
    let label_h = PAD + line_height(LABEL_PX) + PAD;
    let wp = style.world_px.max(16);
    let world = PxRect::new(GAP, header_h, wp + 2 * PAD, label_h + wp + PAD);
    let world_view = PxRect::new(world.x + PAD, world.y + label_h, wp, wp);
    let sizes: Vec<(u32, u32)> = panels
        .iter()
        .map(|p| {
            let l = density_layout(p.width, p.height, &p.density_style(style));
            (l.width, l.height)
        })
        .collect();
    let widest = sizes.iter().map(|s| s.0).max().unwrap_or(0);
    let max_row = (2 * world.w).max(widest);
    let left = world.x + world.w + GAP;
    let (mut x, mut y, mut row_h, mut right) = (0u32, header_h, 0u32, 0u32);
    let mut rects = Vec::with_capacity(panels.len());
    for &(w, h) in &sizes {
        if x > 0 && x + w > max_row {
            x = 0;
            y += row_h + GAP;
            row_h = 0;
        }
        rects.push(PxRect::new(left + x, y, w, h));
        x += w + GAP;
        right = right.max(left + x);
        row_h = row_h.max(h);
    }
    let panels_bottom = if rects.is_empty() {
        header_h
    } else {
        y + row_h
    };
    let width = right
        .max(left)
        .max(text_width("cycle 000000000", HEADER_PX) + 2 * GAP);
    let height = (world.y + world.h).max(panels_bottom) + GAP;
    FrameLayout {
        width,
        height,
        header_h,
        world,
        world_view,
        panels: rects,
    }
}

/// Maps world coordinates (y up) to pixels of a world view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform {
    /// Shown world region `[x0, y0, x1, y1]`.
    pub region: [f32; 4],
    /// Pixels per world unit.
    pub scale: f32,
    /// Pixel position of the region's top-left corner `(x0, y1)`.
    pub origin: [f32; 2],
}

impl WorldTransform {
    /// The transform that shows the scene's bounds and view rectangle with a
    /// small margin, centred in `rect`, keeping the aspect ratio.
    pub fn new(scene: &Scene, rect: PxRect) -> Self {
        let mut r = scene.bounds;
        if !(r[2] > r[0] && r[3] > r[1]) {
            r = [-1.0, -1.0, 1.0, 1.0];
        }
        if let Some((o, s)) = scene.view {
            r = [
                r[0].min(o[0]),
                r[1].min(o[1]),
                r[2].max(o[0] + s[0]),
                r[3].max(o[1] + s[1]),
            ];
        }
        let m = 0.03 * (r[2] - r[0]).max(r[3] - r[1]);
        let region = [r[0] - m, r[1] - m, r[2] + m, r[3] + m];
        let (ww, wh) = (region[2] - region[0], region[3] - region[1]);
        let scale = (rect.w as f32 / ww).min(rect.h as f32 / wh);
        let origin = [
            rect.x as f32 + (rect.w as f32 - ww * scale) / 2.0,
            rect.y as f32 + (rect.h as f32 - wh * scale) / 2.0,
        ];
        WorldTransform {
            region,
            scale,
            origin,
        }
    }

    /// Pixel position of world point `p`.
    pub fn to_px(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.origin[0] + (p[0] - self.region[0]) * self.scale,
            self.origin[1] + (self.region[3] - p[1]) * self.scale,
        ]
    }
}

/// Draws the world into `rect` of `img`; returns the transform used.
pub fn draw_world(img: &mut RgbaImage, rect: PxRect, scene: &Scene) -> WorldTransform {
    fill_rect(
        img,
        rect.x as i64,
        rect.y as i64,
        rect.w as i64,
        rect.h as i64,
        WORLD_BG,
    );
    let t = WorldTransform::new(scene, rect);
    let b = scene.bounds;
    if b[2] > b[0] && b[3] > b[1] {
        let p0 = t.to_px([b[0], b[3]]);
        let p1 = t.to_px([b[2], b[1]]);
        rect_outline(
            img,
            p0[0].round() as i64,
            p0[1].round() as i64,
            (p1[0] - p0[0]).round() as i64,
            (p1[1] - p0[1]).round() as i64,
            1,
            BOUNDS_COLOUR,
        );
    }
    for o in &scene.objects {
        match o.shape {
            ObjectShape::Disc => disc(img, t.to_px(o.center), o.radius * t.scale, OBJECT_COLOUR),
            ObjectShape::Rect => {
                let p0 = t.to_px([o.center[0] - o.size[0] / 2.0, o.center[1] + o.size[1] / 2.0]);
                let p1 = t.to_px([o.center[0] + o.size[0] / 2.0, o.center[1] - o.size[1] / 2.0]);
                fill_rect(
                    img,
                    p0[0].round() as i64,
                    p0[1].round() as i64,
                    (p1[0] - p0[0]).round().max(1.0) as i64,
                    (p1[1] - p0[1]).round().max(1.0) as i64,
                    OBJECT_COLOUR,
                );
            }
        }
    }
    let r = (scene.arm_width * t.scale / 2.0).max(1.5);
    if let Some(first) = scene.arm_segments.first() {
        // The base: a small block under the first joint.
        let b = t.to_px(first[0]);
        let s = (2.0 * r).max(6.0);
        fill_rect(
            img,
            (b[0] - s).round() as i64,
            (b[1] + r * 0.5).round() as i64,
            (2.0 * s).round() as i64,
            (s * 0.6).round().max(2.0) as i64,
            BOUNDS_COLOUR,
        );
    }
    for seg in &scene.arm_segments {
        capsule(img, t.to_px(seg[0]), t.to_px(seg[1]), r, ARM_COLOUR);
    }
    for seg in &scene.arm_segments {
        disc(img, t.to_px(seg[0]), (r * 0.7).max(1.5), JOINT_COLOUR);
    }
    if let Some(last) = scene.arm_segments.last() {
        disc(img, t.to_px(last[1]), (r * 0.45).max(1.0), JOINT_COLOUR);
    }
    if let Some((o, s)) = scene.view {
        let p0 = t.to_px([o[0], o[1] + s[1]]);
        let p1 = t.to_px([o[0] + s[0], o[1]]);
        dashed_rect(img, p0, p1, 5, 1, VIEW_COLOUR);
    }
    t
}

/// The world view alone, `width x height` pixels.
pub fn world_view(scene: &Scene, width: u32, height: u32) -> RgbaImage {
    let mut img = canvas(width, height, WORLD_BG);
    draw_world(&mut img, PxRect::new(0, 0, width, height), scene);
    img
}

/// The environment frame of `cycle` with the default style (circles, thesis
/// grey).
pub fn environment_frame(scene: &Scene, panels: &[PanelImage], cycle: u64) -> RgbaImage {
    environment_frame_styled(scene, panels, cycle, &FrameStyle::default())
}

/// The environment frame of `cycle`.
pub fn environment_frame_styled(
    scene: &Scene,
    panels: &[PanelImage],
    cycle: u64,
    style: &FrameStyle,
) -> RgbaImage {
    let l = frame_layout(panels, style);
    let mut img = canvas(l.width, l.height, FRAME_BG);
    // Header: title on the left, cycle number after it.
    let head = match &style.title {
        Some(t) => format!("{t}    cycle {cycle}"),
        None => format!("cycle {cycle}"),
    };
    draw_text(
        &mut img,
        GAP as i32,
        PAD as i32,
        HEADER_PX,
        TEXT_COLOUR,
        &head,
    );
    // World panel.
    let w = l.world;
    fill_rect(
        &mut img, w.x as i64, w.y as i64, w.w as i64, w.h as i64, PANEL_BG,
    );
    draw_text(
        &mut img,
        (w.x + PAD) as i32,
        (w.y + PAD) as i32,
        LABEL_PX,
        TEXT_COLOUR,
        &format!("World: cycle {cycle}"),
    );
    draw_world(&mut img, l.world_view, scene);
    let lut = Lut::new(style.colormap);
    for (p, r) in panels.iter().zip(&l.panels) {
        draw_density(
            &mut img,
            r.x,
            r.y,
            &p.values,
            p.width,
            p.height,
            &p.density_style(style),
            &lut,
        );
    }
    img
}
