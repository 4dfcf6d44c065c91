//! Minimal SVG line and scatter plots for reports (no plotting dependency): axes with
//! round-number ticks, linear or log-10 y axis, several series per panel, panels in a grid.

use std::fmt::Write as _;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A polyline through the points.
    Line,
    /// A dashed polyline.
    Dashed,
    /// A circle at each point.
    Markers,
}

/// One data series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// (x, y) points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// CSS colour.
    pub color: String,
    /// Drawing style.
    pub style: Style,
}

impl Series {
    /// A series from its parts.
    pub fn new(
        name: impl Into<String>,
        points: Vec<(f64, f64)>,
        color: &str,
        style: Style,
    ) -> Self {
        Self {
            name: name.into(),
            points,
            color: color.to_string(),
            style,
        }
    }
}

/// One panel.
#[derive(Debug, Clone, Default)]
pub struct Plot {
    /// Title above the panel.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Log-10 y axis (non-positive values are skipped).
    pub log_y: bool,
    /// The series.
    pub series: Vec<Series>,
}

const W: f64 = 460.0;
const H: f64 = 300.0;
const ML: f64 = 64.0;
const MR: f64 = 16.0;
const MT: f64 = 28.0;
const MB: f64 = 44.0;

fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 && v.abs() < 1e7 && v.fract() == 0.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Plot {
    /// Draws the panel into `out` with its top-left corner at (ox, oy).
    fn draw(&self, out: &mut String, ox: f64, oy: f64) {
        let ty = |y: f64| if self.log_y { y.log10() } else { y };
        let pts = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter())
                .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.log_y || *y > 0.0))
        };
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(ty(y));
            y1 = y1.max(ty(y));
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 - x0 < 1e-12 {
            x0 -= 0.5;
            x1 += 0.5;
        }
        if y1 - y0 < 1e-12 {
            y0 -= 0.5;
            y1 += 0.5;
        }
        let pad = 0.05 * (y1 - y0);
        let (y0, y1) = if self.log_y {
            (y0.floor(), y1.ceil())
        } else {
            (y0 - pad, y1 + pad)
        };
        let (pw, ph) = (W - ML - MR, H - MT - MB);
        let sx = |x: f64| ox + ML + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| oy + MT + ph - (y - y0) / (y1 - y0) * ph;
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{pw:.1}" height="{ph:.1}" fill="white" stroke="#444"/>"##,
            ox + ML,
            oy + MT
        );
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="13" text-anchor="middle" font-weight="bold">{}</text>"#,
            ox + ML + pw / 2.0,
            oy + 18.0,
            esc(&self.title)
        );
        // x ticks
        let step = nice_step(x1 - x0, 6);
        let mut t = (x0 / step).ceil() * step;
        while t <= x1 + 1e-9 * step {
            if t.abs() < 1e-9 * step {
                t = 0.0; // no "-3e-16" labels
            }
            let _ = writeln!(
                out,
                r##"<line x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="#ddd"/><text x="{0:.1}" y="{3:.1}" font-size="10" text-anchor="middle">{4}</text>"##,
                sx(t),
                oy + MT,
                oy + MT + ph,
                oy + MT + ph + 13.0,
                fmt_tick(t)
            );
            t += step;
        }
        // y ticks
        let ystep = if self.log_y {
            1.0
        } else {
            nice_step(y1 - y0, 5)
        };
        let mut t = (y0 / ystep).ceil() * ystep;
        while t <= y1 + 1e-9 * ystep {
            if t.abs() < 1e-9 * ystep {
                t = 0.0;
            }
            let label = if self.log_y {
                fmt_tick(10f64.powf(t))
            } else {
                fmt_tick(t)
            };
            let _ = writeln!(
                out,
                r##"<line x1="{1:.1}" y1="{0:.1}" x2="{2:.1}" y2="{0:.1}" stroke="#ddd"/><text x="{3:.1}" y="{4:.1}" font-size="10" text-anchor="end">{5}</text>"##,
                sy(t),
                ox + ML,
                ox + ML + pw,
                ox + ML - 4.0,
                sy(t) + 3.0,
                label
            );
            t += ystep;
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#,
            ox + ML + pw / 2.0,
            oy + H - 8.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            out,
            r#"<text x="{0:.1}" y="{1:.1}" font-size="11" text-anchor="middle" transform="rotate(-90 {0:.1} {1:.1})">{2}</text>"#,
            ox + 14.0,
            oy + MT + ph / 2.0,
            esc(&self.y_label)
        );
        for (k, s) in self.series.iter().enumerate() {
            let ok: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.log_y || *y > 0.0))
                .map(|&(x, y)| (sx(x), sy(ty(y))))
                .collect();
            match s.style {
                Style::Line | Style::Dashed => {
                    let d: Vec<String> = ok.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                    let dash = if s.style == Style::Dashed {
                        r#" stroke-dasharray="6 4""#
                    } else {
                        ""
                    };
                    let _ = writeln!(
                        out,
                        r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.6"{dash}/>"#,
                        d.join(" "),
                        s.color
                    );
                }
                Style::Markers => {
                    for (x, y) in &ok {
                        let _ = writeln!(
                            out,
                            r#"<circle cx="{x:.1}" cy="{y:.1}" r="3" fill="{}"/>"#,
                            s.color
                        );
                    }
                }
            }
            let ly = oy + MT + 14.0 + 14.0 * k as f64;
            let _ = writeln!(
                out,
                r#"<rect x="{:.1}" y="{:.1}" width="12" height="3" fill="{}"/><text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
                ox + ML + 8.0,
                ly - 4.0,
                s.color,
                ox + ML + 24.0,
                ly,
                esc(&s.name)
            );
        }
    }
}

/// Renders panels in a grid with `cols` columns as one SVG document.
pub fn render(plots: &[Plot], cols: usize) -> String {
    let cols = cols.max(1);
    let rows = plots.len().div_ceil(cols).max(1);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif">"#,
        W * cols as f64,
        H * rows as f64
    );
    let _ = writeln!(
        out,
        r##"<rect width="100%" height="100%" fill="#fafafa"/>"##
    );
    for (i, p) in plots.iter().enumerate() {
        p.draw(&mut out, W * (i % cols) as f64, H * (i / cols) as f64);
    }
    out.push_str("</svg>\n");
    out
}
