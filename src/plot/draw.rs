//! Rendering with plotters: x–y panels (points and lines) and heat maps, to PNG or SVG.
//! The font is DejaVu Sans, embedded, so text renders without any system font.

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    Points,
    Lines,
    LinesPoints,
    /// a dashed line (an unstable part of a branch)
    Dashed,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub mark: Mark,
    /// palette index; `None` takes the series' position
    pub color: Option<usize>,
    /// a colour of its own (a motion category), before `color`
    pub rgb: Option<(u8, u8, u8)>,
    /// point radius in pixels
    pub radius: u32,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, mark: Mark) -> Self {
        Series { label: label.into(), points, mark, color: None, rgb: None, radius: 1 }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// a horizontal reference line (the zero of a Lyapunov panel)
    pub h_line: Option<f64>,
}

/// A heat map: cells (x0, x1, y0, y1, value) coloured by value on `scale`.
#[derive(Debug, Clone, Default)]
pub struct Heat {
    pub x_label: String,
    pub y_label: String,
    pub value_label: String,
    pub cells: Vec<[f64; 5]>,
    pub scale: Scale,
}

/// How a heat map colours its values.
#[derive(Debug, Clone, Default)]
pub enum Scale {
    /// viridis over the range of the values, in 32 levels, with a colour bar
    #[default]
    Viridis,
    /// blue – white – red, symmetric about 0 (a Lyapunov exponent), with a colour bar
    Diverging,
    /// the value is an index into these (label, colour) pairs, with a legend
    Categories(Vec<Category>),
}

/// The grey of a cell without a value.
const NO_VALUE: RGBColor = RGBColor(230, 230, 230);

/// Blue (−1) – white (0) – red (+1).
fn diverging(t: f64) -> RGBColor {
    if !t.is_finite() {
        return NO_VALUE;
    }
    let t = t.clamp(-1.0, 1.0);
    let (a, b) = if t < 0.0 { ((33.0, 102.0, 172.0), -t) } else { ((178.0, 24.0, 43.0), t) };
    let mix = |u: f64| (255.0 + (u - 255.0) * b).round() as u8;
    RGBColor(mix(a.0), mix(a.1), mix(a.2))
}

pub enum Figure {
    /// panels stacked top to bottom; the first gets `first_share` of the height
    Panels {
        panels: Vec<Panel>,
        first_share: f64,
    },
    Heat(Heat),
}

/// A legend entry of a categorical scale: its label and colour.
pub type Category = (String, (u8, u8, u8));

pub fn color(i: usize) -> RGBColor {
    let (r, g, b) = palette(i);
    RGBColor(r, g, b)
}

pub use super::style::palette;

/// The red of Poincaré points over a phase portrait.
pub const POINCARE_COLOR: usize = 3;

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are DejaVu Sans, a valid TTF: registering cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

/// Renders a figure to `path`: SVG if it ends in `.svg`, PNG otherwise.
pub fn render(path: &Path, size: (u32, u32), title: &str, fig: &Figure) -> Result<(), String> {
    fonts();
    let svg = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(root, title, fig)
    } else {
        let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            draw(root, title, fig)?;
        }
        write_indexed_png(path, size, &rgb)
    }
}

/// Writes an RGB image as an 8-bit palette PNG. Figures have few colours besides the
/// anti-aliasing blends; at most 256 are kept (the most frequent), and every other
/// colour takes its nearest kept one. Dense trajectories then stay well under 200 KB.
pub fn write_indexed_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), String> {
    use std::collections::HashMap;
    let mut count: HashMap<[u8; 3], u32> = HashMap::new();
    for p in rgb.chunks_exact(3) {
        *count.entry([p[0], p[1], p[2]]).or_default() += 1;
    }
    let mut by_freq: Vec<([u8; 3], u32)> = count.into_iter().collect();
    // most frequent first, ties by colour so that the palette is deterministic
    by_freq.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let palette: Vec<[u8; 3]> = by_freq.iter().take(256).map(|c| c.0).collect();
    let dist = |a: [u8; 3], b: [u8; 3]| -> u32 { (0..3).map(|i| (a[i] as i32 - b[i] as i32).pow(2) as u32).sum() };
    let index: HashMap<[u8; 3], u8> = by_freq
        .iter()
        .map(|(c, _)| {
            let best = (0..palette.len()).min_by_key(|&i| dist(*c, palette[i])).unwrap_or(0);
            (*c, best as u8)
        })
        .collect();
    let data: Vec<u8> = rgb.chunks_exact(3).map(|p| index[&[p[0], p[1], p[2]]]).collect();
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Indexed);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_palette(palette.concat());
    enc.set_compression(png::Compression::Best);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(&data).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())
}

fn e<E: std::fmt::Display>(x: E) -> String {
    x.to_string()
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, title: &str, fig: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(e)?;
    let (w, h) = root.dim_in_pixel();
    let title_px = (h as f64 * 0.045).clamp(14.0, 30.0) as u32;
    let root = root.titled(title, ("sans-serif", title_px)).map_err(e)?;
    match fig {
        Figure::Panels { panels, first_share } => {
            if panels.len() == 1 {
                draw_panel(&root, &panels[0], w)?;
            } else {
                let (_, rh) = root.dim_in_pixel();
                let top = (rh as f64 * first_share) as u32;
                let (a, b) = root.split_vertically(top);
                draw_panel(&a, &panels[0], w)?;
                let rest = b.split_evenly((panels.len() - 1, 1));
                for (area, p) in rest.iter().zip(&panels[1..]) {
                    draw_panel(area, p, w)?;
                }
            }
        }
        Figure::Heat(hm) => draw_heat(&root, hm, w)?,
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Finite range of values, padded by 3 % (and widened where it is a single value).
pub fn range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return None;
    }
    if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return Some((lo - d, hi + d));
    }
    let pad = 0.03 * (hi - lo);
    Some((lo - pad, hi + pad))
}

fn font_px(w: u32) -> u32 {
    (w as f64 / 60.0).clamp(11.0, 20.0) as u32
}

type XyChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart over the x and y ranges with label areas sized for the font.
fn xy_chart<'a, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fx: (f64, f64),
    fy: (f64, f64),
    fpx: u32,
) -> Result<XyChart<'a, DB>, String>
where
    DB::ErrorType: 'static,
{
    ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(fpx * 3)
        .y_label_area_size(fpx * 5)
        .build_cartesian_2d(fx.0..fx.1, fy.0..fy.1)
        .map_err(e)
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel, w: u32) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let fx = range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0))).unwrap_or((0.0, 1.0));
    let fy = range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)).chain(p.h_line)).unwrap_or((0.0, 1.0));
    let fpx = font_px(w);
    let mut chart = xy_chart(area, fx, fy, fpx)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label.as_str())
        .y_desc(p.y_label.as_str())
        .label_style(("sans-serif", fpx))
        .axis_desc_style(("sans-serif", fpx + 2))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    if let Some(y) = p.h_line {
        chart.draw_series(LineSeries::new([(fx.0, y), (fx.1, y)], BLACK.mix(0.5))).map_err(e)?;
    }
    let labelled = p.series.iter().filter(|s| !s.label.is_empty()).count();
    for (i, s) in p.series.iter().enumerate() {
        let c = match s.rgb {
            Some((r, g, b)) => RGBColor(r, g, b),
            None => color(s.color.unwrap_or(i)),
        };
        let pts = s.points.iter().copied().filter(|q| q.0.is_finite() && q.1.is_finite());
        let r = s.radius;
        let anno = match s.mark {
            Mark::Points => chart.draw_series(pts.map(|q| Circle::new(q, r, c.filled()))).map_err(e)?,
            // dense trajectories in 1-pixel lines, sparse curves in 2
            Mark::Lines => {
                let w = if s.points.len() > 2000 { 1 } else { 2 };
                chart.draw_series(LineSeries::new(pts, c.stroke_width(w))).map_err(e)?
            }
            Mark::Dashed => chart.draw_series(DashedLineSeries::new(pts, 8, 6, c.stroke_width(2))).map_err(e)?,
            Mark::LinesPoints => {
                chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))).map_err(e)?;
                chart.draw_series(pts.map(|q| Circle::new(q, r.max(3), c.filled()))).map_err(e)?
            }
        };
        if !s.label.is_empty() {
            anno.label(s.label.as_str()).legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        }
    }
    if labelled > 1 || (labelled == 1 && p.series.len() > 1) {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", fpx))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

/// Viridis, by linear interpolation between nine of its stops; t in [0, 1].
pub fn viridis(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |u: f64, v: f64| (u + (v - u) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn draw_heat<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, hm: &Heat, w: u32) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let fpx = font_px(w);
    let (aw, _) = area.dim_in_pixel();
    let bar_w = if matches!(hm.scale, Scale::Categories(_)) { fpx * 13 } else { fpx * 9 };
    let (main, bar) = area.split_horizontally(aw - bar_w.min(aw / 3));
    let fx = range(hm.cells.iter().flat_map(|c| [c[0], c[1]])).unwrap_or((0.0, 1.0));
    let fy = range(hm.cells.iter().flat_map(|c| [c[2], c[3]])).unwrap_or((0.0, 1.0));
    let mut fv = range(hm.cells.iter().map(|c| c[4])).unwrap_or((0.0, 1.0));
    if let Scale::Diverging = hm.scale {
        let m = fv.0.abs().max(fv.1.abs());
        fv = (-m, m);
    }
    // 32 colour levels: a discrete scale reads as well and compresses far better.
    const LEVELS: f64 = 32.0;
    let t = |v: f64| (((v - fv.0) / (fv.1 - fv.0) * LEVELS).floor().min(LEVELS - 1.0) + 0.5) / LEVELS;
    let paint = |v: f64| -> RGBColor {
        match &hm.scale {
            _ if !v.is_finite() => NO_VALUE,
            Scale::Viridis => viridis(t(v)),
            Scale::Diverging => diverging(2.0 * t(v) - 1.0),
            Scale::Categories(c) => c.get(v as usize).map(|(_, (r, g, b))| RGBColor(*r, *g, *b)).unwrap_or(NO_VALUE),
        }
    };
    let mut chart = xy_chart(&main, fx, fy, fpx)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(hm.x_label.as_str())
        .y_desc(hm.y_label.as_str())
        .label_style(("sans-serif", fpx))
        .axis_desc_style(("sans-serif", fpx + 2))
        .draw()
        .map_err(e)?;
    chart.draw_series(hm.cells.iter().map(|c| Rectangle::new([(c[0], c[2]), (c[1], c[3])], paint(c[4]).filled()))).map_err(e)?;
    if let Scale::Categories(cats) = &hm.scale {
        // a legend of the categories present, top to bottom
        let present: Vec<usize> = (0..cats.len()).filter(|&i| hm.cells.iter().any(|c| c[4] as usize == i)).collect();
        let (_, bh) = bar.dim_in_pixel();
        let row = (fpx as i32 * 3 / 2).max(1);
        let top = (bh as i32 - row * present.len() as i32).max(0) / 2;
        for (k, &i) in present.iter().enumerate() {
            let y = top + k as i32 * row;
            let (r, g, b) = cats[i].1;
            bar.draw(&Rectangle::new([(8, y), (8 + fpx as i32, y + fpx as i32)], RGBColor(r, g, b).filled())).map_err(e)?;
            bar.draw(&Text::new(cats[i].0.clone(), (14 + fpx as i32, y), ("sans-serif", fpx).into_font())).map_err(e)?;
        }
        return Ok(());
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin(12)
        .margin_left(4)
        .x_label_area_size(fpx * 3)
        .y_label_area_size(fpx * 4)
        .build_cartesian_2d(0.0..1.0, fv.0..fv.1)
        .map_err(e)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(hm.value_label.as_str())
        .label_style(("sans-serif", fpx))
        .axis_desc_style(("sans-serif", fpx))
        .draw()
        .map_err(e)?;
    let n = 128;
    cb.draw_series((0..n).map(|i| {
        let v0 = fv.0 + (fv.1 - fv.0) * i as f64 / n as f64;
        let v1 = fv.0 + (fv.1 - fv.0) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, v0), (1.0, v1)], paint(0.5 * (v0 + v1)).filled())
    }))
    .map_err(e)?;
    Ok(())
}
