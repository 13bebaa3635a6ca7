//! SVG pictures: one user unit per cell, `cell_px` pixels per unit; episodes play with SMIL.

use std::fmt::{self, Write as _};

use alpha_core::{Cell, HostGrid};

use super::{
    AnimationOptions, FREE_COLOUR, GRID_LINE_COLOUR, GRID_LINE_MIN_PX, OBSTACLE_COLOUR, OUTLINE_COLOUR, Picture,
    Trajectory, agent_colour,
};

/// Radius of agent discs and node circles, in cells.
const RADIUS: f32 = 0.36;
/// Width of outlines, in cells.
const STROKE: f32 = 0.08;

/// A map picture with its marks and nodes.
pub(super) fn picture(picture: &Picture<'_>) -> String {
    // Writing to a `String` cannot fail.
    build_picture(picture).unwrap_or_default()
}

/// An animated episode.
pub(super) fn animation(trajectory: &Trajectory<'_>, cell_px: u32, options: &AnimationOptions) -> String {
    build_animation(trajectory, cell_px, options).unwrap_or_default()
}

fn build_picture(picture: &Picture<'_>) -> Result<String, fmt::Error> {
    let grid = picture.grid;
    let mut out = String::new();
    open_map(&mut out, grid, picture.cell_px)?;
    for (cell, colour) in picture.marks.iter().filter(|(c, _)| grid.contains(*c)) {
        let (x, y) = (cell.col, cell.row);
        writeln!(
            out,
            r#"<rect x="{x}" y="{y}" width="1" height="1" fill="{}"/>"#,
            colour.hex()
        )?;
    }
    writeln!(out, "</g>")?;
    for (cell, colour) in picture.nodes.iter().filter(|(c, _)| grid.contains(*c)) {
        let (x, y) = centre(*cell);
        writeln!(
            out,
            r#"<circle class="node" cx="{x}" cy="{y}" r="{RADIUS}" fill="{}" stroke="{}" stroke-width="{STROKE}"/>"#,
            colour.hex(),
            OUTLINE_COLOUR.hex()
        )?;
    }
    writeln!(out, "</svg>")?;
    Ok(out)
}

fn build_animation(traj: &Trajectory<'_>, cell_px: u32, options: &AnimationOptions) -> Result<String, fmt::Error> {
    let steps = traj.states.len();
    let timing = format!(
        r#"dur="{}ms" calcMode="discrete" repeatCount="indefinite""#,
        steps as u64 * u64::from(options.frame_delay_ms.max(1))
    );
    let mut out = String::new();
    open_map(&mut out, traj.grid, cell_px)?;
    writeln!(out, "</g>")?;

    // Trails, oldest first; parked off the map before the agent has moved `age` times.
    for i in 0..traj.goals.len() {
        for age in (1..=options.trail).rev() {
            let opacity = 0.6 * (1.0 - (age - 1) as f32 / options.trail as f32);
            let values = join((0..steps).map(|t| match t.checked_sub(age) {
                Some(past) => format!("{} {}", traj.states[past][i].col, traj.states[past][i].row),
                None => "-2 -2".into(),
            }));
            writeln!(
                out,
                r#"<rect class="trail" width="1" height="1" fill="{}" opacity="{opacity:.3}" transform="translate(-2 -2)" shape-rendering="crispEdges"><animateTransform attributeName="transform" type="translate" values="{values}" {timing}/></rect>"#,
                agent_colour(i).hex()
            )?;
        }
    }

    for (i, goal) in traj.goals.iter().enumerate() {
        writeln!(
            out,
            r#"<rect class="goal" x="{}" y="{}" width="0.7" height="0.7" fill="none" stroke="{}" stroke-width="0.1"/>"#,
            f32::from(goal.col) + 0.15,
            f32::from(goal.row) + 0.15,
            agent_colour(i).hex()
        )?;
    }

    // Agents: position, and an outline shown while the agent stands on its goal.
    for (i, &goal) in traj.goals.iter().enumerate() {
        let at = |t: usize| traj.states[t][i];
        let (x0, y0) = centre(at(0));
        let positions = join((0..steps).map(|t| {
            let (x, y) = centre(at(t));
            format!("{x} {y}")
        }));
        let arrived = join((0..steps).map(|t| if at(t) == goal { "1" } else { "0" }.to_string()));
        writeln!(
            out,
            r#"<circle class="agent" id="agent-{i}" r="{RADIUS}" fill="{}" stroke="{}" stroke-width="{STROKE}" stroke-opacity="{}" transform="translate({x0} {y0})"><animateTransform attributeName="transform" type="translate" values="{positions}" {timing}/><animate attributeName="stroke-opacity" values="{arrived}" {timing}/></circle>"#,
            agent_colour(i).hex(),
            OUTLINE_COLOUR.hex(),
            u8::from(at(0) == goal)
        )?;
    }

    // Step counter: one text per step, visible during its own slot of the loop.
    let font = 14.0 / cell_px as f32;
    for t in 0..steps {
        let (start, end) = (t as f64 / steps as f64, (t + 1) as f64 / steps as f64);
        let (values, times) = match (t, t + 1 == steps) {
            (0, true) => (String::new(), String::new()),
            (0, false) => ("1;0".into(), format!("0;{end:.6}")),
            (_, true) => ("0;1".into(), format!("0;{start:.6}")),
            _ => ("0;1;0".into(), format!("0;{start:.6};{end:.6}")),
        };
        let animation = if values.is_empty() {
            String::new()
        } else {
            format!(r#"<animate attributeName="opacity" values="{values}" keyTimes="{times}" {timing}/>"#)
        };
        writeln!(
            out,
            r##"<text class="step" x="{:.3}" y="{:.3}" font-size="{font:.3}" font-family="monospace" fill="#000000" stroke="#ffffff" stroke-width="{:.3}" paint-order="stroke" opacity="{}">t = {t}{animation}</text>"##,
            font * 0.3,
            font * 1.1,
            font * 0.2,
            u8::from(t == 0)
        )?;
    }
    writeln!(out, "</svg>")?;
    Ok(out)
}

/// The `<svg>` element, the free background, grid lines and obstacles, inside an open
/// crisp-edged `<g>` the caller closes.
fn open_map(out: &mut String, grid: &HostGrid, cell_px: u32) -> fmt::Result {
    let (w, h) = (grid.width(), grid.height());
    let px = |cells: usize| cells as u64 * u64::from(cell_px);
    writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" viewBox="0 0 {w} {h}">"#,
        px(w),
        px(h)
    )?;
    writeln!(out, r#"<g shape-rendering="crispEdges">"#)?;
    writeln!(out, r#"<rect width="{w}" height="{h}" fill="{}"/>"#, FREE_COLOUR.hex())?;
    if cell_px >= GRID_LINE_MIN_PX {
        let mut d = String::new();
        (1..h).try_for_each(|r| write!(d, "M0 {r}H{w}"))?;
        (1..w).try_for_each(|c| write!(d, "M{c} 0V{h}"))?;
        let stroke = 1.0 / cell_px as f32;
        writeln!(
            out,
            r#"<path fill="none" stroke="{}" stroke-width="{stroke:.4}" d="{d}"/>"#,
            GRID_LINE_COLOUR.hex()
        )?;
    }
    // Obstacles as horizontal runs, one sub-path each.
    let mut d = String::new();
    for row in 0..h {
        // Grid sides fit in u16 (`Error::SideTooLong`), so the conversions cannot fail on a grid's own cells.
        let blocked = |col: usize| match (u16::try_from(row), u16::try_from(col)) {
            (Ok(r), Ok(c)) => !grid.is_free(Cell::new(r, c)),
            _ => true,
        };
        let mut col = 0;
        while col < w {
            if blocked(col) {
                let start = col;
                while col < w && blocked(col) {
                    col += 1;
                }
                write!(d, "M{start} {row}h{}v1h-{}z", col - start, col - start)?;
            }
            col += 1;
        }
    }
    if !d.is_empty() {
        writeln!(out, r#"<path fill="{}" d="{d}"/>"#, OBSTACLE_COLOUR.hex())?;
    }
    Ok(())
}

/// Centre of `cell` in user units.
fn centre(cell: Cell) -> (f32, f32) {
    (f32::from(cell.col) + 0.5, f32::from(cell.row) + 0.5)
}

fn join(items: impl Iterator<Item = String>) -> String {
    items.collect::<Vec<_>>().join(";")
}
