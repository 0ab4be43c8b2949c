//! Figures (plotters): coverage over time, one curve per policy, like the book's Fig. 8.11, and
//! the radio experiments' line charts.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// The quartiles (q1, median, q3) of `v` by the nearest-rank rule (`None` when empty).
pub fn quartiles(mut v: Vec<f64>) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some((at(0.25), at(0.5), at(0.75)))
}

/// Tick by tick, the quartiles of coverage curves of different lengths (a finished run stays
/// at its last value): `(q1, median, q3)` per tick.
pub fn quartile_curves(curves: &[&[f32]]) -> Vec<(f64, f64, f64)> {
    let len = curves.iter().map(|c| c.len()).max().unwrap_or(0);
    (0..len)
        .map(|t| {
            let v = curves
                .iter()
                .map(|c| c.get(t).or(c.last()).copied().unwrap_or(0.0) as f64)
                .collect();
            quartiles(v).expect("at least one curve")
        })
        .collect()
}

/// One series of a chart.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Its points, in order of x; a single point is drawn as a mark alone.
    pub points: Vec<(f64, f64)>,
    /// The inter-quartile band over seeds around it, `(x, q1, q3)` (empty: none).
    pub band: Vec<(f64, f64, f64)>,
}

impl Series {
    /// A line without a band.
    pub fn line(points: Vec<(f64, f64)>) -> Series {
        Series {
            points,
            band: Vec::new(),
        }
    }
}

/// A line chart: axes, labels and one line (with point marks) per series, inter-quartile
/// bands, the Okabe–Ito colours (colour-blind safe; yellow left out on white).
pub struct Chart<'a> {
    /// The caption.
    pub title: &'a str,
    /// The x axis' label.
    pub x_desc: &'a str,
    /// The y axis' label.
    pub y_desc: &'a str,
    /// The series by name.
    pub series: &'a BTreeMap<String, Series>,
    /// Mark each point (for sparse series).
    pub marks: bool,
    /// Whether x counts whole things (ticks, rounds): tick labels without decimals.
    pub x_integer: bool,
}

/// The `i`-th Okabe–Ito colour (yellow left out).
fn colour(i: usize) -> RGBColor {
    const OKABE_ITO: [(u8, u8, u8); 7] = [
        (0, 114, 178),
        (230, 159, 0),
        (0, 158, 115),
        (213, 94, 0),
        (204, 121, 167),
        (86, 180, 233),
        (0, 0, 0),
    ];
    let (r, g, b) = OKABE_ITO[i % OKABE_ITO.len()];
    RGBColor(r, g, b)
}

/// A tick label: whole numbers without a decimal point.
fn label(v: f64, integer: bool) -> String {
    if integer || v.fract().abs() < 1e-9 {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, c: &Chart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let pts = || c.series.values().flat_map(|s| s.points.iter());
    let x_max = pts().map(|p| p.0).fold(1e-9, f64::max);
    let y_top = c.series.values().flat_map(|s| s.band.iter().map(|b| b.2));
    let y_max = pts().map(|p| p.1).chain(y_top).fold(1e-9, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max, 0f64..y_max)
        .map_err(|e| anyhow!("{e:?}"))?;
    let integer = c.x_integer;
    chart
        .configure_mesh()
        .x_desc(c.x_desc)
        .y_desc(c.y_desc)
        .x_label_formatter(&|v| label(*v, integer))
        .y_label_formatter(&|v| label(*v, false))
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    for (i, (name, s)) in c.series.iter().enumerate() {
        draw_series(&mut chart, name, s, colour(i), c.marks)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    root.present().map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
}

type Plot<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_series<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    name: &str,
    s: &Series,
    color: RGBColor,
    marks: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    if !s.band.is_empty() {
        let mut outline: Vec<(f64, f64)> = s.band.iter().map(|b| (b.0, b.1)).collect();
        outline.extend(s.band.iter().rev().map(|b| (b.0, b.2)));
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                color.mix(0.2).filled(),
            )))
            .map_err(|e| anyhow!("{e:?}"))?;
    }
    let step = (s.points.len() / 2000).max(1);
    let style = color.stroke_width(2);
    let legend = move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 20, y)], style);
    if s.points.len() > 1 {
        chart
            .draw_series(LineSeries::new(
                s.points.iter().step_by(step).copied(),
                style,
            ))
            .map_err(|e| anyhow!("{e:?}"))?
            .label(name.to_string())
            .legend(legend);
    }
    if marks || s.points.len() == 1 {
        let dots = chart
            .draw_series(s.points.iter().map(|p| Circle::new(*p, 5, color.filled())))
            .map_err(|e| anyhow!("{e:?}"))?;
        if s.points.len() == 1 {
            dots.label(name.to_string())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
        }
    }
    Ok(())
}

/// Writes a chart as SVG and PNG.
pub fn chart(svg: &Path, png: &Path, c: &Chart) -> Result<()> {
    draw(SVGBackend::new(svg, (900, 560)).into_drawing_area(), c)?;
    draw(BitMapBackend::new(png, (900, 560)).into_drawing_area(), c)?;
    Ok(())
}

/// Writes the coverage figure (coverage in % over ticks: the median per name with its
/// inter-quartile band over seeds) as SVG and PNG.
pub fn coverage(
    svg: &Path,
    png: &Path,
    title: &str,
    curves: &BTreeMap<String, Vec<(f64, f64, f64)>>,
) -> Result<()> {
    let series: BTreeMap<String, Series> = curves
        .iter()
        .map(|(k, c)| {
            let at = |t: usize| (t + 1) as f64;
            let s = Series {
                points: c
                    .iter()
                    .enumerate()
                    .map(|(t, q)| (at(t), 100.0 * q.1))
                    .collect(),
                band: c
                    .iter()
                    .enumerate()
                    .step_by((c.len() / 1000).max(1))
                    .map(|(t, q)| (at(t), 100.0 * q.0, 100.0 * q.2))
                    .collect(),
            };
            (k.clone(), s)
        })
        .collect();
    chart(
        svg,
        png,
        &Chart {
            title,
            x_desc: "tick",
            y_desc: "coverage (%)",
            series: &series,
            marks: false,
            x_integer: true,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_by_nearest_rank() {
        // Five values: ranks 0..4, q1 at rank 1, the median at 2, q3 at 3.
        assert_eq!(
            quartiles(vec![5.0, 1.0, 4.0, 2.0, 3.0]),
            Some((2.0, 3.0, 4.0))
        );
        assert_eq!(quartiles(vec![7.0]), Some((7.0, 7.0, 7.0)));
        assert_eq!(quartiles(Vec::new()), None);
        let (a, b) = ([0.2f32, 1.0], [0.4f32]);
        let q = quartile_curves(&[&a, &b]);
        assert_eq!(q.len(), 2);
        assert!((q[1].1 - 0.4).abs() < 1e-6 || (q[1].1 - 1.0).abs() < 1e-6);
        assert_eq!(label(500.0, true), "500");
        assert_eq!(label(0.25, false), "0.25");
    }

    #[test]
    fn a_chart_with_bands_and_a_single_point_draws() {
        let dir = std::env::temp_dir().join(format!("robowire-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut series = BTreeMap::new();
        series.insert(
            "fixed".to_string(),
            Series {
                points: vec![(0.1, 900.0), (0.3, 1000.0)],
                band: vec![(0.1, 850.0, 950.0), (0.3, 950.0, 1100.0)],
            },
        );
        series.insert(
            "ideal (PER 0)".to_string(),
            Series::line(vec![(0.0, 880.0)]),
        );
        let c = Chart {
            title: "t",
            x_desc: "PER",
            y_desc: "ticks",
            series: &series,
            marks: true,
            x_integer: false,
        };
        chart(&dir.join("c.svg"), &dir.join("c.png"), &c).unwrap();
        let svg = std::fs::read_to_string(dir.join("c.svg")).unwrap();
        assert!(svg.contains("ideal (PER 0)") && svg.contains("fixed"));
        assert!(
            svg.contains("#0072B2") || svg.contains("rgb(0,114,178)"),
            "Okabe–Ito blue"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_median_curve_holds_finished_runs_at_their_last_value() {
        let a = [0.1f32, 0.5, 1.0];
        let b = [0.2f32, 0.4];
        let c = [0.3f32, 0.6, 0.9, 1.0];
        let m: Vec<f32> = quartile_curves(&[&a, &b, &c])
            .iter()
            .map(|q| q.1 as f32)
            .collect();
        assert_eq!(m, vec![0.2, 0.5, 0.9, 1.0]);
    }
}
