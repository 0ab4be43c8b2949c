//! Figures (plotters): coverage over time, one curve per policy, like the book's Fig. 8.11, and
//! the radio experiments' line charts.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// The median, tick by tick, of coverage curves of different lengths (a finished run stays at
/// its last value).
pub fn median_curve(curves: &[&[f32]]) -> Vec<f32> {
    let len = curves.iter().map(|c| c.len()).max().unwrap_or(0);
    (0..len)
        .map(|t| {
            let mut v: Vec<f32> = curves
                .iter()
                .map(|c| c.get(t).or(c.last()).copied().unwrap_or(0.0))
                .collect();
            v.sort_by(f32::total_cmp);
            v[v.len() / 2]
        })
        .collect()
}

/// A line chart: axes, labels and one line (with point marks) per series.
pub struct Chart<'a> {
    /// The caption.
    pub title: &'a str,
    /// The x axis' label.
    pub x_desc: &'a str,
    /// The y axis' label.
    pub y_desc: &'a str,
    /// The series, `(x, y)` points in order of x.
    pub series: &'a BTreeMap<String, Vec<(f64, f64)>>,
    /// Mark each point (for sparse series).
    pub marks: bool,
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, c: &Chart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let pts = || c.series.values().flatten();
    let x_max = pts().map(|p| p.0).fold(1e-9, f64::max);
    let y_max = pts().map(|p| p.1).fold(1e-9, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max, 0f64..y_max)
        .map_err(|e| anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc(c.x_desc)
        .y_desc(c.y_desc)
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    for (i, (name, line)) in c.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let step = (line.len() / 2000).max(1);
        chart
            .draw_series(LineSeries::new(
                line.iter().step_by(step).copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e:?}"))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        if c.marks {
            chart
                .draw_series(line.iter().map(|p| Circle::new(*p, 4, color.filled())))
                .map_err(|e| anyhow!("{e:?}"))?;
        }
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

/// Writes a chart as SVG and PNG.
pub fn chart(svg: &Path, png: &Path, c: &Chart) -> Result<()> {
    draw(SVGBackend::new(svg, (900, 560)).into_drawing_area(), c)?;
    draw(BitMapBackend::new(png, (900, 560)).into_drawing_area(), c)?;
    Ok(())
}

/// Writes the coverage figure (coverage in % over ticks, one curve per name) as SVG and PNG.
pub fn coverage(
    svg: &Path,
    png: &Path,
    title: &str,
    curves: &BTreeMap<String, Vec<f32>>,
) -> Result<()> {
    let series: BTreeMap<String, Vec<(f64, f64)>> = curves
        .iter()
        .map(|(k, c)| {
            let pts = c
                .iter()
                .enumerate()
                .map(|(t, v)| ((t + 1) as f64, 100.0 * *v as f64))
                .collect();
            (k.clone(), pts)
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
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_curve_holds_finished_runs_at_their_last_value() {
        let a = [0.1f32, 0.5, 1.0];
        let b = [0.2f32, 0.4];
        let c = [0.3f32, 0.6, 0.9, 1.0];
        let m = median_curve(&[&a, &b, &c]);
        assert_eq!(m, vec![0.2, 0.5, 0.9, 1.0]);
    }
}
