//! Pictures decoded back: PNG and GIF pixels, SVG structure, errors and atomic writes.

use std::fs::{self, File};
use std::io::BufReader;
use std::path::Path;

use alpha_core::{Cell, HostGrid};
use alpha_train::render::{
    AnimationOptions, FREE_COLOUR, GRID_LINE_COLOUR, OBSTACLE_COLOUR, Picture, RenderError, Rgb, Trajectory,
    agent_colour, map_png, map_svg,
};

/// 6 rows × 8 columns with a wall in column 4, rows 1..=4.
fn walled_grid() -> HostGrid {
    let mut grid = HostGrid::new(6, 8).unwrap();
    for row in 1..=4 {
        grid.set_blocked(Cell::new(row, 4), true).unwrap();
    }
    grid
}

fn goals() -> Vec<Cell> {
    vec![Cell::new(0, 3), Cell::new(5, 5), Cell::new(4, 2)]
}

/// Agent 0 walks right along row 0, agent 1 left along row 5, agent 2 down column 2.
fn states() -> Vec<Vec<Cell>> {
    let rows = [
        [(0, 0), (5, 7), (2, 2)],
        [(0, 1), (5, 6), (3, 2)],
        [(0, 2), (5, 5), (4, 2)],
        [(0, 3), (5, 5), (4, 2)],
        [(0, 3), (5, 5), (4, 2)],
    ];
    rows.iter()
        .map(|r| r.iter().map(|&(row, col)| Cell::new(row, col)).collect())
        .collect()
}

fn options(cell_px: u32) -> AnimationOptions {
    AnimationOptions {
        cell_px: Some(cell_px),
        frame_delay_ms: 300,
        trail: 8,
    }
}

/// Width, height and RGB pixels of a PNG.
fn read_png(path: &Path) -> (u32, u32, Vec<Rgb>) {
    let decoder = png::Decoder::new(BufReader::new(File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let px = buf[..info.buffer_size()]
        .chunks(3)
        .map(|c| Rgb::new(c[0], c[1], c[2]))
        .collect();
    (info.width, info.height, px)
}

/// A decoded GIF, its frames composited.
struct Gif {
    /// Screen size.
    width: u16,
    height: u16,
    loops: bool,
    frames: Vec<GifFrame>,
}

struct GifFrame {
    /// The rectangle the frame draws: `(left, top, width, height)`.
    rect: (u16, u16, u16, u16),
    /// Centiseconds.
    delay: u16,
    /// The whole picture once this frame is drawn over the ones before it.
    picture: Vec<Rgb>,
}

impl Gif {
    /// Sum of the frame delays, in centiseconds.
    fn duration(&self) -> u32 {
        self.frames.iter().map(|f| u32::from(f.delay)).sum()
    }

    /// The picture shown `time` centiseconds into the animation.
    fn at(&self, time: u32) -> &[Rgb] {
        let mut end = 0;
        for frame in &self.frames {
            end += u32::from(frame.delay);
            if time < end {
                return &frame.picture;
            }
        }
        panic!("the animation ends at {end} cs, before {time} cs");
    }

    /// The picture of each of `steps` steps shown `delay` centiseconds each.
    fn steps(&self, steps: usize, delay: u32) -> Vec<&[Rgb]> {
        (0..steps as u32).map(|t| self.at(t * delay)).collect()
    }
}

/// Decodes a GIF and composites its frames: each frame's rectangle is drawn over the picture
/// the frames before it left, skipping transparent pixels.
fn read_gif(path: &Path) -> Gif {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(File::open(path).unwrap()).unwrap();
    let (width, height) = (decoder.width(), decoder.height());
    let mut canvas = vec![Rgb::new(0, 0, 0); usize::from(width) * usize::from(height)];
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        let rect = (frame.left, frame.top, frame.width, frame.height);
        assert!(
            frame.left + frame.width <= width && frame.top + frame.height <= height,
            "frame {rect:?} off the {width} × {height} screen"
        );
        if frames.is_empty() {
            assert_eq!(rect, (0, 0, width, height), "the first frame covers the screen");
        }
        assert_eq!(frame.dispose, gif::DisposalMethod::Keep);
        for (i, c) in frame.buffer.chunks(4).enumerate() {
            if c[3] != 0 {
                let (x, y) = (i % usize::from(frame.width), i / usize::from(frame.width));
                let at = (usize::from(frame.top) + y) * usize::from(width) + usize::from(frame.left) + x;
                canvas[at] = Rgb::new(c[0], c[1], c[2]);
            }
        }
        frames.push(GifFrame {
            rect,
            delay: frame.delay,
            picture: canvas.clone(),
        });
    }
    Gif {
        width,
        height,
        loops: decoder.repeat() == gif::Repeat::Infinite,
        frames,
    }
}

/// Checks that step `t` of `pictures` (80 px wide, 10 px a cell) shows every agent of
/// `states[t]` at its cell and the wall.
fn assert_agents_shown(pictures: &[&[Rgb]], states: &[Vec<Cell>]) {
    assert_eq!(pictures.len(), states.len());
    for (t, (picture, state)) in pictures.iter().zip(states).enumerate() {
        for (i, &cell) in state.iter().enumerate() {
            assert_eq!(centre(picture, 80, 10, cell), agent_colour(i), "agent {i} at step {t}");
        }
        assert_eq!(centre(picture, 80, 10, Cell::new(2, 4)), OBSTACLE_COLOUR, "step {t}");
    }
}

/// Pixel at the centre of `cell`.
fn centre(px: &[Rgb], width: u32, cell_px: u32, cell: Cell) -> Rgb {
    let x = u32::from(cell.col) * cell_px + cell_px / 2;
    let y = u32::from(cell.row) * cell_px + cell_px / 2;
    px[(y * width + x) as usize]
}

/// Whether `c` is `agent` blended over the free colour, neither one nor the other.
fn is_trail_of(c: Rgb, agent: Rgb) -> bool {
    let f = FREE_COLOUR;
    let between = |c: u8, a: u8, f: u8| a.min(f) <= c && c <= a.max(f);
    c != agent && c != f && between(c.r, agent.r, f.r) && between(c.g, agent.g, f.g) && between(c.b, agent.b, f.b)
}

/// Names of the entries of `dir`.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn map_png_has_grid_size_and_map_colours() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.png");
    let grid = walled_grid();
    map_png(&grid, 10, &path).unwrap();
    let (w, h, px) = read_png(&path);
    assert_eq!((w, h), (80, 60));
    assert_eq!(centre(&px, w, 10, Cell::new(2, 4)), OBSTACLE_COLOUR);
    assert_eq!(centre(&px, w, 10, Cell::new(0, 0)), FREE_COLOUR);
    assert_eq!(centre(&px, w, 10, Cell::new(5, 7)), FREE_COLOUR);
    // The left pixel column of cell (0, 1) is a grid line; obstacles carry none.
    assert_eq!(px[(5 * w + 10) as usize], GRID_LINE_COLOUR);
    assert_eq!(px[(20 * w + 40) as usize], OBSTACLE_COLOUR);
    assert_eq!(entries(dir.path()), ["map.png"]);
}

#[test]
fn small_cells_have_no_grid_lines() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.png");
    map_png(&walled_grid(), 3, &path).unwrap();
    let (w, h, px) = read_png(&path);
    assert_eq!((w, h), (24, 18));
    assert!(px.iter().all(|&c| c == FREE_COLOUR || c == OBSTACLE_COLOUR));
    assert_eq!(px.iter().filter(|&&c| c == OBSTACLE_COLOUR).count(), 4 * 9);
}

#[test]
fn picture_draws_marks_and_nodes_over_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let grid = walled_grid();
    let (skeleton, node) = (Rgb::new(0x9e, 0xc5, 0xfe), Rgb::new(0xd6, 0x27, 0x28));
    let mut picture = Picture::new(&grid).with_cell_px(12);
    picture
        .marks((0..8).map(|col| Cell::new(0, col)), skeleton)
        .node(Cell::new(0, 2), node)
        .mark(Cell::new(40, 40), skeleton);
    assert_eq!(picture.size_px(), (96, 72));

    let png = dir.path().join("overlay.png");
    picture.write(&png).unwrap();
    let (w, _, px) = read_png(&png);
    assert_eq!(centre(&px, w, 12, Cell::new(0, 5)), skeleton);
    assert_eq!(centre(&px, w, 12, Cell::new(0, 2)), node);
    assert_eq!(centre(&px, w, 12, Cell::new(1, 5)), FREE_COLOUR);

    let svg_path = dir.path().join("overlay.svg");
    picture.write(&svg_path).unwrap();
    let svg = fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches(r#"class="node""#).count(), 1);
    assert_eq!(svg.matches(r##"fill="#9ec5fe""##).count(), 8);

    let err = picture.write(&dir.path().join("overlay.gif")).unwrap_err();
    assert!(matches!(err, RenderError::UnsupportedFormat { .. }), "{err}");
}

#[test]
fn map_svg_draws_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.svg");
    map_svg(&walled_grid(), 10, &path).unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains(r#"width="80" height="60" viewBox="0 0 8 6""#));
    // The wall: one run a row.
    assert_eq!(svg.matches("h1v1h-1z").count(), 4);
}

#[test]
fn auto_cell_size_gives_about_800_px() {
    let grid = walled_grid();
    assert_eq!(Picture::new(&grid).size_px(), (800, 600));
    let big = HostGrid::new(256, 256).unwrap();
    assert_eq!(Picture::new(&big).size_px(), (768, 768));
}

#[test]
fn gif_composites_to_every_step_with_agents_at_their_cells() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.gif");
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    trajectory.write(&path, &options(10)).unwrap();
    let gif = read_gif(&path);
    assert!(gif.loops);
    assert_eq!((gif.width, gif.height), (80, 60));
    assert!(gif.frames.len() <= states.len());
    assert_eq!(gif.duration(), states.len() as u32 * 30);
    let steps = gif.steps(states.len(), 30);
    assert_agents_shown(&steps, &states);
    // At step 2 agent 0 left (0, 1) one step ago: a blend of its colour and the background.
    assert!(is_trail_of(centre(steps[2], 80, 10, Cell::new(0, 1)), agent_colour(0)));
    // Without a trail the cell is free again.
    let no_trail = dir.path().join("no-trail.gif");
    let options = AnimationOptions {
        trail: 0,
        ..options(10)
    };
    trajectory.write(&no_trail, &options).unwrap();
    let gif = read_gif(&no_trail);
    let steps = gif.steps(states.len(), 30);
    assert_agents_shown(&steps, &states);
    assert_eq!(centre(steps[2], 80, 10, Cell::new(0, 1)), FREE_COLOUR);
}

#[test]
fn gif_merges_repeated_steps_and_draws_only_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.gif");
    let grid = walled_grid();
    let goals = goals();
    // The agents stand still for 20 steps after the last move.
    let mut states = states();
    states.extend(std::iter::repeat_n(states[4].clone(), 20));
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    trajectory.write(&path, &options(10)).unwrap();
    let gif = read_gif(&path);
    // Once the trails have faded (8 steps) every step looks the same.
    assert!(gif.frames.len() < states.len(), "{} frames", gif.frames.len());
    assert!(gif.frames.len() <= 3 + 8 + 1, "{} frames", gif.frames.len());
    assert_eq!(gif.duration(), states.len() as u32 * 30);
    assert_agents_shown(&gif.steps(states.len(), 30), &states);

    // Without trails the frames are the moves, and step 3 only moves agent 0 from (0, 2) to
    // its goal (0, 3): that frame covers those two cells at most.
    let options = AnimationOptions {
        trail: 0,
        ..options(10)
    };
    trajectory.write(&path, &options).unwrap();
    let gif = read_gif(&path);
    assert_eq!(gif.frames.len(), 4);
    assert_eq!(
        gif.frames.iter().map(|f| f.delay).collect::<Vec<_>>(),
        [30, 30, 30, 22 * 30]
    );
    assert_agents_shown(&gif.steps(states.len(), 30), &states);
    let (left, top, width, height) = gif.frames[3].rect;
    assert!(
        left >= 20 && left + width <= 40 && top + height <= 10,
        "{:?}",
        gif.frames[3].rect
    );
}

#[test]
fn gif_splits_delays_too_long_for_one_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.gif");
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    // 400 s a step: the last two steps together exceed the 655.35 s a frame can hold.
    let options = AnimationOptions {
        frame_delay_ms: 400_000,
        trail: 0,
        ..options(10)
    };
    trajectory.write(&path, &options).unwrap();
    let gif = read_gif(&path);
    assert_eq!(gif.frames.len(), 5);
    assert_eq!(gif.duration(), states.len() as u32 * 40_000);
    assert_agents_shown(&gif.steps(states.len(), 40_000), &states);
}

#[test]
fn png_shows_the_last_step() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("last.png");
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    trajectory.write(&path, &options(16)).unwrap();
    let (w, h, px) = read_png(&path);
    assert_eq!((w, h), (128, 96));
    for (i, &cell) in states[4].iter().enumerate() {
        assert_eq!(centre(&px, w, 16, cell), agent_colour(i));
    }
    // Agent 0 started on (0, 0) four steps ago.
    assert!(is_trail_of(centre(&px, w, 16, Cell::new(0, 0)), agent_colour(0)));
}

#[test]
fn svg_animates_every_agent_over_every_step() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.svg");
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    trajectory.write(&path, &options(10)).unwrap();
    let svg = fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg"));
    assert_eq!(svg.matches(r#"class="agent""#).count(), 3);
    assert_eq!(svg.matches(r#"class="goal""#).count(), 3);
    assert_eq!(svg.matches(r#"class="trail""#).count(), 3 * 8);
    assert_eq!(svg.matches(r#"class="step""#).count(), states.len());
    assert!(svg.contains(r#"dur="1500ms""#));
    for (i, agent) in svg.split(r#"<circle class="agent""#).skip(1).enumerate() {
        let values = agent.split(r#"values=""#).nth(1).unwrap().split('"').next().unwrap();
        let frames: Vec<&str> = values.split(';').collect();
        assert_eq!(frames.len(), states.len());
        let last = states[4][i];
        assert_eq!(
            frames[4],
            format!("{} {}", f32::from(last.col) + 0.5, f32::from(last.row) + 0.5)
        );
    }
    assert!(svg.contains(r#"repeatCount="indefinite""#));
    assert!(svg.contains(r#"calcMode="discrete""#));
}

#[test]
fn unknown_extension_is_an_error_naming_the_formats() {
    let dir = tempfile::tempdir().unwrap();
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    for name in ["episode.bmp", "episode"] {
        let path = dir.path().join(name);
        let err = trajectory.write(&path, &options(10)).unwrap_err();
        assert!(matches!(err, RenderError::UnsupportedFormat { .. }), "{err}");
        let message = err.to_string();
        assert!(
            message.contains(name) && message.contains(".gif") && message.contains(".svg"),
            "{message}"
        );
        assert!(!path.exists());
    }
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn missing_folder_is_an_error_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let (grid, goals, states) = (walled_grid(), goals(), states());
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states,
    };
    for name in ["episode.gif", "episode.svg", "episode.png"] {
        let path = dir.path().join("missing").join(name);
        let err = trajectory.write(&path, &options(10)).unwrap_err();
        assert!(matches!(err, RenderError::Io(_)), "{err}");
        assert!(err.to_string().contains(&path.display().to_string()), "{err}");
        assert!(!path.exists());
    }
    let err = map_png(&grid, 10, &dir.path().join("missing/map.png")).unwrap_err();
    assert!(matches!(err, RenderError::Io(_)), "{err}");
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn invalid_input_is_an_error_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.gif");
    let grid = walled_grid();
    let goals = goals();
    let check = |states: &[Vec<Cell>], goals: &[Cell], options: &AnimationOptions| {
        let trajectory = Trajectory {
            grid: &grid,
            goals,
            states,
        };
        let err = trajectory.write(&path, options).unwrap_err();
        assert!(err.to_string().contains("episode.gif"), "{err}");
        assert!(!path.exists());
        err
    };
    let err = check(&[], &goals, &options(10));
    assert!(matches!(err, RenderError::Invalid { .. }), "{err}");
    let mut short = states();
    short[2].pop();
    assert!(matches!(
        check(&short, &goals, &options(10)),
        RenderError::Invalid { .. }
    ));
    let mut off_map = states();
    off_map[1][0] = Cell::new(6, 0);
    assert!(matches!(
        check(&off_map, &goals, &options(10)),
        RenderError::Invalid { .. }
    ));
    assert!(matches!(
        check(&states(), &goals, &options(0)),
        RenderError::Invalid { .. }
    ));
    assert!(matches!(
        check(&states(), &goals, &options(10_000)),
        RenderError::TooLarge { .. }
    ));
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn rewriting_replaces_the_file_without_leftovers() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.png");
    let grid = walled_grid();
    map_png(&grid, 10, &path).unwrap();
    map_png(&grid, 5, &path).unwrap();
    assert_eq!(read_png(&path).0, 40);
    assert_eq!(entries(dir.path()), ["map.png"]);
}

/// A larger scene in every format; set `RENDER_SAMPLE_DIR` to keep the files.
#[test]
fn sample_scene_in_every_format() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = std::env::var_os("RENDER_SAMPLE_DIR").map_or_else(|| tmp.path().to_path_buf(), Into::into);
    let (height, width) = (20u16, 30u16);
    let mut grid = HostGrid::new(height.into(), width.into()).unwrap();
    for row in 0..height {
        for col in 0..width {
            let wall = (col == 10 && row != 4 && row != 15) || (row == 10 && col > 14 && col != 22);
            let pillar = (row * 7 + col * 13) % 17 == 0 && col != 10 && row != 10;
            if wall || pillar {
                grid.set_blocked(Cell::new(row, col), true).unwrap();
            }
        }
    }
    // Five agents walking straight lines on free rows/columns, padded with waits.
    let paths: Vec<Vec<Cell>> = (0..5u16)
        .map(|i| {
            let row = [1, 4, 15, 18, 12][usize::from(i)];
            (2..28)
                .map(|col| Cell::new(row, col))
                .filter(|c| grid.is_free(*c))
                .take(14 + 2 * usize::from(i))
                .collect()
        })
        .collect();
    let steps = paths.iter().map(Vec::len).max().unwrap();
    let states: Vec<Vec<Cell>> = (0..steps)
        .map(|t| paths.iter().map(|p| p[t.min(p.len() - 1)]).collect())
        .collect();
    let goals: Vec<Cell> = paths.iter().map(|p| *p.last().unwrap()).collect();
    let trajectory = Trajectory {
        grid: &grid,
        goals: &goals,
        states: &states[..steps - 3],
    };
    let options = AnimationOptions::default();
    for name in ["sample.gif", "sample.svg", "sample.png"] {
        trajectory.write(&dir.join(name), &options).unwrap();
    }
    let gif = read_gif(&dir.join("sample.gif"));
    assert_eq!((gif.width, gif.height), (780, 520));
    assert!(gif.frames.len() <= steps - 3);
    assert_eq!(gif.duration(), (steps as u32 - 3) * 25);

    let mut picture = Picture::new(&grid);
    picture
        .marks(
            (0..height).map(|row| Cell::new(row, 5)).filter(|c| grid.is_free(*c)),
            Rgb::new(0x9e, 0xc5, 0xfe),
        )
        .node(Cell::new(4, 5), Rgb::new(0xd6, 0x27, 0x28))
        .node(Cell::new(13, 5), Rgb::new(0xd6, 0x27, 0x28));
    picture.write(&dir.join("sample-map.png")).unwrap();
    picture.write(&dir.join("sample-map.svg")).unwrap();
    assert_eq!(read_png(&dir.join("sample-map.png")).0, 780);
}
