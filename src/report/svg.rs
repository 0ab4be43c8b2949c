//! The report's figures as inline SVG, drawn from values with no I/O: line charts with
//! integer tick axes and inter-quartile bands, and the axes, ticks and palette they share.
//! Colours are the Okabe–Ito palette, safe for colour-blind readers; text is the page's font.

use std::fmt::Write;

/// The Okabe–Ito palette, darkest first, yellow last (it is faint on white).
pub const PALETTE: [&str; 8] = [
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#000000", "#F0E442",
];

/// The `i`-th colour of [`PALETTE`], cycling over all but yellow (too faint for lines and
/// marks on white).
pub fn colour(i: usize) -> &'static str {
    PALETTE[i % (PALETTE.len() - 1)]
}

/// Escapes text for SVG and HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Axis ticks over `[lo, hi]`: about `n` round steps (1, 2 or 5 times a power of ten), at
/// least 1 apart when `integer`.
pub fn ticks(lo: f64, hi: f64, n: usize, integer: bool) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let mut step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    if integer {
        step = step.max(1.0).round();
    }
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick's label: integers without a decimal point, else as few decimals as the step needs.
pub fn label(v: f64, integer: bool) -> String {
    if integer || (v.fract() == 0.0 && v.abs() < 1e15) {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// One line of a chart.
#[derive(Clone, Debug, Default)]
pub struct Line {
    /// Its legend entry.
    pub name: String,
    /// Its points in order of x.
    pub points: Vec<(f64, f64)>,
    /// A band around it: `(x, low, high)` (the inter-quartile range over seeds).
    pub band: Vec<(f64, f64, f64)>,
    /// Drawn dashed (a reference, not a measurement).
    pub dashed: bool,
    /// Each point marked (sparse series, or a single point).
    pub marks: bool,
    /// Its colour; `None` takes the palette's next.
    pub colour: Option<&'static str>,
}

/// A line chart.
#[derive(Clone, Debug, Default)]
pub struct Chart {
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// The lines.
    pub lines: Vec<Line>,
    /// Whether x counts whole things (ticks, rounds): integer tick labels.
    pub x_integer: bool,
    /// The y range; `None` fits the data (from 0).
    pub y_range: Option<(f64, f64)>,
    /// Vertical reference lines: `(x, label)`.
    pub marks_x: Vec<(f64, String)>,
}

/// The plot area of a chart: pixel size and margins, and the data ranges it maps.
struct Frame {
    w: f64,
    h: f64,
    left: f64,
    top: f64,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    const W: f64 = 760.0;
    const H: f64 = 340.0;

    fn px(&self, x: f64) -> f64 {
        let (lo, hi) = self.x;
        self.left + (x - lo) / (hi - lo).max(1e-12) * self.w
    }

    fn py(&self, y: f64) -> f64 {
        let (lo, hi) = self.y;
        self.top + self.h - (y - lo) / (hi - lo).max(1e-12) * self.h
    }
}

impl Chart {
    fn frame(&self) -> Frame {
        let xs = self.lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
        let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        for (x, _) in &self.marks_x {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
        }
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if x1 - x0 < 1e-9 {
            (x0, x1) = (x0 - 1.0, x1 + 1.0);
        }
        let y = self.y_range.unwrap_or_else(|| {
            let top = self
                .lines
                .iter()
                .flat_map(|l| {
                    l.points
                        .iter()
                        .map(|p| p.1)
                        .chain(l.band.iter().map(|b| b.2))
                })
                .fold(0.0f64, f64::max);
            (0.0, if top > 0.0 { top * 1.05 } else { 1.0 })
        });
        Frame {
            w: Frame::W - 90.0,
            h: Frame::H - 70.0,
            left: 70.0,
            top: 16.0,
            x: (x0, x1),
            y,
        }
    }

    /// The chart as an `<svg>` element, with its legend below the plot.
    pub fn to_svg(&self) -> String {
        let f = self.frame();
        let rows = self.lines.len().div_ceil(3) as f64;
        let height = Frame::H + 20.0 * rows;
        let mut s = format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {} {height}" width="{}" height="{height}" role="img">"#,
            Frame::W,
            Frame::W
        );
        self.axes(&mut s, &f);
        for (i, line) in self.lines.iter().enumerate() {
            draw_line(&mut s, &f, line, line.colour.unwrap_or(colour(i)));
        }
        for (k, (x, text)) in self.marks_x.iter().enumerate() {
            let px = f.px(*x);
            // Labels near the right edge go to the line's left; each on its own row.
            let (tx, anchor) = if px > f.left + 0.75 * f.w {
                (px - 3.0, "end")
            } else {
                (px + 3.0, "start")
            };
            let _ = write!(
                s,
                r##"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}" stroke="#555" stroke-dasharray="2 3"/><text x="{tx:.1}" y="{:.1}" font-size="11" fill="#333" text-anchor="{anchor}">{}</text>"##,
                f.top,
                f.top + f.h,
                f.top + 11.0 + 13.0 * k as f64,
                esc(text)
            );
        }
        self.legend(&mut s, &f);
        s.push_str("</svg>");
        s
    }

    fn axes(&self, s: &mut String, f: &Frame) {
        let _ = write!(
            s,
            r##"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="#999"/>"##,
            f.left, f.top, f.w, f.h
        );
        for x in ticks(f.x.0, f.x.1, 8, self.x_integer) {
            let px = f.px(x);
            let _ = write!(
                s,
                r##"<line x1="{px:.1}" y1="{b:.1}" x2="{px:.1}" y2="{:.1}" stroke="#999"/><text x="{px:.1}" y="{:.1}" font-size="12" text-anchor="middle">{}</text>"##,
                f.top + f.h + 5.0,
                f.top + f.h + 19.0,
                label(x, self.x_integer),
                b = f.top + f.h
            );
        }
        for y in ticks(f.y.0, f.y.1, 5, false) {
            let py = f.py(y);
            let _ = write!(
                s,
                r##"<line x1="{:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" font-size="12" text-anchor="end">{}</text>"##,
                f.left,
                f.left + f.w,
                f.left - 6.0,
                py + 4.0,
                label(y, false)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="13" text-anchor="middle">{}</text><text transform="translate(16 {:.1}) rotate(-90)" font-size="13" text-anchor="middle">{}</text>"#,
            f.left + f.w / 2.0,
            f.top + f.h + 38.0,
            esc(&self.x_label),
            f.top + f.h / 2.0,
            esc(&self.y_label)
        );
    }

    fn legend(&self, s: &mut String, f: &Frame) {
        for (i, line) in self.lines.iter().enumerate() {
            let c = line.colour.unwrap_or(colour(i));
            let x = f.left + (i % 3) as f64 * 230.0;
            let y = Frame::H + 4.0 + (i / 3) as f64 * 20.0;
            let dash = if line.dashed {
                r#" stroke-dasharray="6 4""#
            } else {
                ""
            };
            let _ = write!(
                s,
                r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{c}" stroke-width="3"{dash}/><text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
                x + 24.0,
                x + 30.0,
                y + 4.0,
                esc(&line.name)
            );
        }
    }
}

/// At most about 1,500 of `points`, evenly taken, the last always kept.
fn thin<T: Copy>(points: &[T]) -> Vec<T> {
    let step = points.len().div_ceil(1500).max(1);
    let mut out: Vec<T> = points.iter().step_by(step).copied().collect();
    if let Some(last) = points.last() {
        if points.len() > 1 && !(points.len() - 1).is_multiple_of(step) {
            out.push(*last);
        }
    }
    out
}

fn draw_line(s: &mut String, f: &Frame, line: &Line, c: &str) {
    if !line.band.is_empty() {
        let band = thin(&line.band);
        let mut d = String::new();
        for (i, (x, lo, _)) in band.iter().enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if i == 0 { "M" } else { "L" },
                f.px(*x),
                f.py(*lo)
            );
        }
        for (x, _, hi) in band.iter().rev() {
            let _ = write!(d, "L{:.1},{:.1} ", f.px(*x), f.py(*hi));
        }
        let _ = write!(
            s,
            r#"<path d="{d}Z" fill="{c}" fill-opacity="0.18" stroke="none"/>"#
        );
    }
    let pts = thin(&line.points);
    let dash = if line.dashed {
        r#" stroke-dasharray="6 4""#
    } else {
        ""
    };
    if pts.len() > 1 {
        let d: String = pts
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", f.px(*x), f.py(*y)))
            .collect::<Vec<_>>()
            .join(" ");
        let _ = write!(
            s,
            r#"<polyline points="{d}" fill="none" stroke="{c}" stroke-width="2"{dash}/>"#
        );
    }
    if line.marks || pts.len() == 1 {
        for (x, y) in &pts {
            let _ = write!(
                s,
                r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{c}"/>"#,
                f.px(*x),
                f.py(*y)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_axes_have_whole_steps_and_labels_without_a_point() {
        assert_eq!(
            ticks(0.0, 1000.0, 5, true),
            [0.0, 200.0, 400.0, 600.0, 800.0, 1000.0]
        );
        // A short integer axis never steps by fractions.
        assert_eq!(ticks(1.0, 3.0, 8, true), [1.0, 2.0, 3.0]);
        let labels: Vec<String> = ticks(0.0, 1.0, 5, false)
            .into_iter()
            .map(|v| label(v, false))
            .collect();
        assert_eq!(labels, ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert_eq!(label(500.0, true), "500");
        assert_eq!(label(2.0, false), "2");
        assert_eq!(label(0.25, false), "0.25");
    }

    #[test]
    fn a_chart_draws_every_line_band_and_legend_entry() {
        let chart = Chart {
            x_label: "tick".into(),
            y_label: "coverage (%)".into(),
            lines: vec![
                Line {
                    name: "a & b".into(),
                    points: vec![(1.0, 10.0), (2.0, 20.0)],
                    band: vec![(1.0, 5.0, 15.0), (2.0, 15.0, 25.0)],
                    ..Line::default()
                },
                Line {
                    name: "ideal".into(),
                    points: vec![(0.0, 30.0)],
                    ..Line::default()
                },
            ],
            x_integer: true,
            marks_x: vec![(2.0, "lower bound".into())],
            ..Chart::default()
        };
        let svg = chart.to_svg();
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert_eq!(svg.matches("<path").count(), 1, "the band");
        assert_eq!(
            svg.matches("<circle").count(),
            1,
            "a single point is marked"
        );
        assert!(svg.contains("a &amp; b") && svg.contains("lower bound"));
        assert!(svg.contains(PALETTE[0]) && svg.contains(PALETTE[1]));
        assert!(
            !svg.contains(">0.5<"),
            "no fractional tick on an integer axis"
        );
    }

    #[test]
    fn thinning_keeps_the_last_point() {
        let pts: Vec<u32> = (0..4000).collect();
        let t = thin(&pts);
        assert!(t.len() <= 1501);
        assert_eq!(*t.last().unwrap(), 3999);
    }
}
