//! Figures for the stack: a [`Figure`] of one or more [`Chart`] panels (lines, markers, circles,
//! optional equal axes) drawn once with `plotters` into SVG text and into a PNG file.
//!
//! Text is rendered through plotters' `ab_glyph` feature with DejaVu Sans, committed in
//! `plot/fonts/` with its licence and compiled into the binary, so neither backend needs a
//! system font or fontconfig. The crate knows nothing of the stack: the sweep's figures and
//! `stack plot` build their charts from their own data.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::{Path, PathBuf};

/// The font every text of a figure uses (DejaVu Sans 2.37, Bitstream Vera licence, see
/// `plot/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// A drawing backend's error (plotters' error types differ per backend).
pub type BackendError = Box<dyn std::error::Error + Send + Sync>;

/// Why a figure could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The font compiled into the crate does not load.
    #[error("plot: the committed font plot/fonts/DejaVuSans.ttf is unreadable")]
    Font,
    /// Drawing into a backend failed.
    #[error("plot: {0}")]
    Draw(#[source] BackendError),
    /// The SVG text could not be finished.
    #[error("svg: {0}")]
    Svg(#[source] BackendError),
    /// The PNG file could not be encoded or written.
    #[error("{path}: cannot write the PNG: {source}")]
    Png {
        /// The PNG file.
        path: PathBuf,
        /// The bitmap backend's error.
        #[source]
        source: BackendError,
    },
    /// The output directory could not be created.
    #[error("{dir}: cannot create: {source}")]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The SVG file could not be written.
    #[error("{path}: cannot write: {source}")]
    Write {
        /// The SVG file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

fn register_font() -> Result<(), PlotError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    ok.then_some(()).ok_or(PlotError::Font)
}

/// An RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour(pub u8, pub u8, pub u8);

impl Colour {
    /// Red (the seed's "nearest" trajectory).
    pub const RED: Colour = Colour(214, 39, 40);
    /// Blue (the seed's "furthest" trajectory).
    pub const BLUE: Colour = Colour(31, 119, 180);
    /// Green.
    pub const GREEN: Colour = Colour(44, 160, 44);
    /// Orange.
    pub const ORANGE: Colour = Colour(255, 127, 14);
    /// Purple.
    pub const PURPLE: Colour = Colour(148, 103, 189);
    /// Grey.
    pub const GREY: Colour = Colour(127, 127, 127);
    /// Black.
    pub const BLACK: Colour = Colour(0, 0, 0);
    /// A palette for series without a meaning of their own.
    pub const PALETTE: [Colour; 6] = [
        Colour::BLUE,
        Colour::ORANGE,
        Colour::GREEN,
        Colour::RED,
        Colour::PURPLE,
        Colour::GREY,
    ];

    fn rgb(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }
}

/// A polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Points (x, y); non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: Colour,
    /// Stroke width, px.
    pub width: u32,
}

/// The shape of a marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// A filled dot.
    Dot,
    /// A cross (x).
    Cross,
    /// An open triangle.
    Triangle,
}

/// Points marked with a shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Markers {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: Colour,
    /// Shape.
    pub shape: Shape,
    /// Size, px.
    pub size: u32,
}

/// A circle in data coordinates (an obstacle, the chair's outline).
#[derive(Debug, Clone, PartialEq)]
pub struct Circle {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// Centre (x, y).
    pub centre: (f64, f64),
    /// Radius in data units.
    pub radius: f64,
    /// Colour.
    pub colour: Colour,
    /// Filled (translucent) or outline only.
    pub filled: bool,
}

/// One panel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Chart {
    /// Panel title.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Lines.
    pub lines: Vec<Line>,
    /// Marker sets.
    pub markers: Vec<Markers>,
    /// Circles.
    pub circles: Vec<Circle>,
    /// Same scale on both axes (a map): the y range is widened to match the panel's aspect.
    pub equal_axes: bool,
    /// Fixed x range (absent: the data's).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (absent: the data's).
    pub y_range: Option<(f64, f64)>,
}

impl Chart {
    /// A panel with a title and axis labels.
    pub fn new(title: &str, x_label: &str, y_label: &str) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            ..Self::default()
        }
    }

    /// Adds a line.
    pub fn line(mut self, label: &str, colour: Colour, points: Vec<(f64, f64)>) -> Self {
        self.lines.push(Line {
            label: label.into(),
            points,
            colour,
            width: 2,
        });
        self
    }

    /// Adds markers.
    pub fn markers(
        mut self,
        label: &str,
        colour: Colour,
        shape: Shape,
        points: Vec<(f64, f64)>,
    ) -> Self {
        self.markers.push(Markers {
            label: label.into(),
            points,
            colour,
            shape,
            size: 6,
        });
        self
    }

    /// Adds a circle.
    pub fn circle(mut self, label: &str, colour: Colour, centre: (f64, f64), radius: f64) -> Self {
        self.circles.push(Circle {
            label: label.into(),
            centre,
            radius,
            colour,
            filled: true,
        });
        self
    }

    /// The data's bounding box (circles included), with a margin; fixed ranges win.
    fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
        let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
        let mut add = |x: f64, y: f64| {
            if x.is_finite() && y.is_finite() {
                xs = (xs.0.min(x), xs.1.max(x));
                ys = (ys.0.min(y), ys.1.max(y));
            }
        };
        for l in &self.lines {
            l.points.iter().for_each(|&(x, y)| add(x, y));
        }
        for m in &self.markers {
            m.points.iter().for_each(|&(x, y)| add(x, y));
        }
        for c in &self.circles {
            add(c.centre.0 - c.radius, c.centre.1 - c.radius);
            add(c.centre.0 + c.radius, c.centre.1 + c.radius);
        }
        let pad = |r: (f64, f64)| {
            if !(r.0.is_finite() && r.1.is_finite()) {
                (0.0, 1.0)
            } else if r.1 - r.0 < 1e-12 {
                (r.0 - 0.5, r.1 + 0.5)
            } else {
                let m = 0.05 * (r.1 - r.0);
                (r.0 - m, r.1 + m)
            }
        };
        (
            self.x_range.unwrap_or_else(|| pad(xs)),
            self.y_range.unwrap_or_else(|| pad(ys)),
        )
    }
}

/// A figure: panels in a grid of `columns`, each `panel_size` pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title above all panels (empty: none).
    pub title: String,
    /// Panels, row by row.
    pub panels: Vec<Chart>,
    /// Panels per row (at least 1).
    pub columns: usize,
    /// Size of one panel, px.
    pub panel_size: (u32, u32),
}

impl Figure {
    /// A figure of `panels` in `columns` columns of 640 x 400 px panels.
    pub fn new(title: &str, panels: Vec<Chart>, columns: usize) -> Self {
        Self {
            title: title.into(),
            panels,
            columns: columns.max(1),
            panel_size: (640, 400),
        }
    }

    /// Whole size in px.
    pub fn size(&self) -> (u32, u32) {
        let cols = self.columns.clamp(1, self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        let title = if self.title.is_empty() { 0 } else { 36 };
        (
            self.panel_size.0 * cols as u32,
            self.panel_size.1 * rows as u32 + title,
        )
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> Result<String, PlotError> {
        register_font()?;
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size()).into_drawing_area();
            self.draw(&root)?;
            root.present().map_err(|e| PlotError::Svg(e.into()))?;
        }
        Ok(text)
    }

    /// Writes the figure as a PNG file.
    pub fn write_png(&self, path: &Path) -> Result<(), PlotError> {
        register_font()?;
        let root = BitMapBackend::new(path, self.size()).into_drawing_area();
        self.draw(&root)?;
        root.present().map_err(|e| PlotError::Png {
            path: path.to_path_buf(),
            source: e.into(),
        })
    }

    /// Writes `DIR/STEM.svg` and `DIR/STEM.png`; returns both paths.
    pub fn save(&self, dir: &Path, stem: &str) -> Result<[PathBuf; 2], PlotError> {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
            dir: dir.to_path_buf(),
            source,
        })?;
        let svg = dir.join(format!("{stem}.svg"));
        let text = self.to_svg()?;
        std::fs::write(&svg, text).map_err(|source| PlotError::Write {
            path: svg.clone(),
            source,
        })?;
        let png = dir.join(format!("{stem}.png"));
        self.write_png(&png)?;
        Ok([svg, png])
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), PlotError>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(e.into());
        root.fill(&WHITE).map_err(err)?;
        let area = if self.title.is_empty() {
            root.clone()
        } else {
            root.titled(&self.title, (FAMILY, 24)).map_err(err)?
        };
        let cols = self.columns.clamp(1, self.panels.len().max(1));
        let rows = self.panels.len().div_ceil(cols).max(1);
        for (chart, cell) in self.panels.iter().zip(area.split_evenly((rows, cols))) {
            draw_chart(chart, &cell).map_err(err)?;
        }
        Ok(())
    }
}

/// The cartesian chart a panel draws into.
type Ctx<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one panel into `area`: its mesh, circles, lines and markers, and a legend when any
/// series is labelled.
fn draw_chart<DB: DrawingBackend>(
    chart: &Chart,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let ((x0, x1), (y0, y1)) = plot_ranges(chart, area.dim_in_pixel());
    let mut ctx = ChartBuilder::on(area)
        .caption(&chart.title, (FAMILY, 17))
        .margin(8)
        .x_label_area_size(38)
        .y_label_area_size(58)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    ctx.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .light_line_style(WHITE)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    let mut legend = false;
    for c in &chart.circles {
        legend |= draw_circle(&mut ctx, c)?;
    }
    for l in &chart.lines {
        legend |= draw_line(&mut ctx, l)?;
    }
    for m in &chart.markers {
        legend |= draw_markers(&mut ctx, m)?;
    }
    if legend {
        ctx.configure_series_labels()
            .label_font((FAMILY, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}

/// The x and y ranges of `chart` in a cell of `(w, h)` px: its bounds, with y widened to x's
/// scale for equal axes.
fn plot_ranges(chart: &Chart, (w, h): (u32, u32)) -> ((f64, f64), (f64, f64)) {
    let ((x0, x1), (mut y0, mut y1)) = chart.bounds();
    if chart.equal_axes {
        // Plot area is roughly the cell less the label margins: widen y to x's scale.
        let (pw, ph) = (
            w.saturating_sub(80).max(1) as f64,
            h.saturating_sub(90).max(1) as f64,
        );
        let want = (x1 - x0) * ph / pw;
        if want > y1 - y0 {
            let mid = 0.5 * (y0 + y1);
            (y0, y1) = (mid - 0.5 * want, mid + 0.5 * want);
        }
    }
    ((x0, x1), (y0, y1))
}

/// Draws circle `c` (a polygon outline, filled if asked); true when it has a legend entry.
fn draw_circle<DB: DrawingBackend>(
    ctx: &mut Ctx<'_, DB>,
    c: &Circle,
) -> Result<bool, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut legend = false;
    let col = c.colour.rgb();
    // A polygon, so the circle keeps its data radius on both axes.
    let pts: Vec<(f64, f64)> = (0..=64)
        .map(|k| {
            let a = k as f64 / 64.0 * std::f64::consts::TAU;
            (
                c.centre.0 + c.radius * a.cos(),
                c.centre.1 + c.radius * a.sin(),
            )
        })
        .collect();
    let outline = ctx.draw_series(std::iter::once(PathElement::new(
        pts.clone(),
        col.stroke_width(1),
    )))?;
    if c.filled {
        let s = ctx.draw_series(std::iter::once(Polygon::new(pts, col.mix(0.35).filled())))?;
        if !c.label.is_empty() {
            legend = true;
            s.label(c.label.as_str()).legend(move |(x, y)| {
                plotters::element::Circle::new((x + 10, y), 5, col.mix(0.35).filled())
            });
        }
    } else if !c.label.is_empty() {
        legend = true;
        outline.label(c.label.as_str()).legend(move |(x, y)| {
            plotters::element::Circle::new((x + 10, y), 5, col.stroke_width(1))
        });
    }
    Ok(legend)
}

/// Draws line `l`, split at its non-finite points; true when it has a legend entry.
fn draw_line<DB: DrawingBackend>(
    ctx: &mut Ctx<'_, DB>,
    l: &Line,
) -> Result<bool, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut legend = false;
    let col = l.colour.rgb();
    let style = col.stroke_width(l.width);
    // Split at non-finite points (gaps), so a NaN never draws across the panel.
    let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for &(x, y) in &l.points {
        if x.is_finite() && y.is_finite() {
            if let Some(s) = segments.last_mut() {
                s.push((x, y));
            }
        } else if segments.last().is_some_and(|s| !s.is_empty()) {
            segments.push(Vec::new());
        }
    }
    let s = ctx.draw_series(
        segments
            .into_iter()
            .filter(|s| !s.is_empty())
            .map(|s| PathElement::new(s, style)),
    )?;
    if !l.label.is_empty() {
        legend = true;
        s.label(l.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(legend)
}

/// Draws the marker set `m` (its finite points); true when it has a legend entry.
fn draw_markers<'a, DB: DrawingBackend + 'a>(
    ctx: &mut Ctx<'a, DB>,
    m: &Markers,
) -> Result<bool, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut legend = false;
    let col = m.colour.rgb();
    let size = m.size as i32;
    let pts = m
        .points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let s = match m.shape {
        Shape::Dot => ctx.draw_series(
            pts.map(|p| plotters::element::Circle::new(p, size / 2 + 1, col.filled())),
        )?,
        Shape::Cross => ctx.draw_series(pts.map(|p| Cross::new(p, size, col.stroke_width(2))))?,
        Shape::Triangle => {
            ctx.draw_series(pts.map(|p| TriangleMarker::new(p, size, col.stroke_width(2))))?
        }
    };
    if !m.label.is_empty() {
        legend = true;
        let shape = m.shape;
        s.label(m.label.as_str()).legend(move |(x, y)| {
            let e: DynElement<'static, DB, (i32, i32)> = match shape {
                Shape::Dot => {
                    plotters::element::Circle::new((x + 10, y), 4, col.filled()).into_dyn()
                }
                Shape::Cross => Cross::new((x + 10, y), 5, col.stroke_width(2)).into_dyn(),
                Shape::Triangle => {
                    TriangleMarker::new((x + 10, y), 5, col.stroke_width(2)).into_dyn()
                }
            };
            e
        });
    }
    Ok(legend)
}

#[cfg(test)]
mod tests;
