//! Writes a sample evaluation figure, success rate and makespan, as SVG: the look of
//! `alpha_train::plot` without running an evaluation.
//!
//! `cargo run -p alpha-train --example plot_sample -- DIR` writes `DIR/sr.svg` and `DIR/ms.svg`.

use std::path::PathBuf;

use alpha_train::plot::{self, Figure, Panel, PlotOptions, Series, XScale, YRange};

const POLICIES: [&str; 5] = [
    "pibt",
    "lacam",
    "odrm",
    "model:alpha.blob@int8",
    "model:alpha-long-training-run.blob@f32",
];
const TEAMS: [f64; 6] = [4.0, 8.0, 16.0, 32.0, 64.0, 128.0];

/// A made-up curve for policy `p` on map `m`: success falls and makespan grows with the team.
fn figure(y_label: &str, value: impl Fn(usize, usize, usize) -> f64) -> Figure {
    let panels = ["20 × 20", "40 × 40", "80 × 80"]
        .iter()
        .enumerate()
        .map(|(m, title)| Panel {
            title: (*title).to_owned(),
            series: POLICIES
                .iter()
                .enumerate()
                .map(|(p, label)| Series {
                    label: (*label).to_owned(),
                    // ODRM runs out of time on the largest teams: those points are missing.
                    points: TEAMS
                        .iter()
                        .enumerate()
                        .filter(|&(t, _)| !(p == 2 && t >= 4 + m.min(1)))
                        .map(|(t, &agents)| (agents, value(m, p, t)))
                        .collect(),
                })
                .collect(),
        })
        .collect();
    Figure {
        x_label: "agents".to_owned(),
        y_label: y_label.to_owned(),
        panels,
    }
}

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".to_owned()));
    let sr = figure("success rate", |m, p, t| {
        let hardness = (t as f64 + 1.0) / (6.0 - m as f64 * 1.5 + p as f64 * 0.7);
        (1.0 - hardness * hardness * 0.3).clamp(0.0, 1.0)
    });
    let ms = figure("makespan", |m, p, t| {
        (40.0 * (m as f64 + 1.0) + 12.0 * t as f64 * t as f64 * (1.0 + 0.1 * p as f64)).min(512.0)
    });
    let log2 = |y_range| PlotOptions {
        x_scale: XScale::Log2,
        y_range,
        ..PlotOptions::default()
    };
    std::fs::write(
        dir.join("sr.svg"),
        plot::svg(&sr, &log2(YRange::Fixed { min: 0.0, max: 1.0 }))?,
    )?;
    std::fs::write(
        dir.join("ms.svg"),
        plot::svg(&ms, &log2(YRange::Data { include_zero: true }))?,
    )?;
    Ok(())
}
