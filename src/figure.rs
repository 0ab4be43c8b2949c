//! Figures (plotters): coverage over time, one curve per policy, like the book's Fig. 8.11.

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

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    curves: &BTreeMap<String, Vec<f32>>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    let max_t = curves.values().map(|c| c.len()).max().unwrap_or(1).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0..max_t, 0f32..100f32)
        .map_err(|e| anyhow!("{e:?}"))?;
    chart
        .configure_mesh()
        .x_desc("tick")
        .y_desc("coverage (%)")
        .draw()
        .map_err(|e| anyhow!("{e:?}"))?;
    for (i, (name, c)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let step = (c.len() / 2000).max(1);
        chart
            .draw_series(LineSeries::new(
                c.iter()
                    .enumerate()
                    .step_by(step)
                    .map(|(t, v)| (t + 1, 100.0 * v)),
                color.stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e:?}"))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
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

/// Writes the coverage figure as SVG and PNG.
pub fn coverage(
    svg: &Path,
    png: &Path,
    title: &str,
    curves: &BTreeMap<String, Vec<f32>>,
) -> Result<()> {
    draw(
        SVGBackend::new(svg, (900, 560)).into_drawing_area(),
        title,
        curves,
    )?;
    draw(
        BitMapBackend::new(png, (900, 560)).into_drawing_area(),
        title,
        curves,
    )?;
    Ok(())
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
