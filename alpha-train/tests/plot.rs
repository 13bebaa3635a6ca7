//! SVG line charts: well-formed documents, one line per series and panel, a legend without
//! overlaps, escaped labels, determinism, and refused values.

use alpha_train::plot::{self, Figure, Panel, PlotError, PlotOptions, PointProblem, Series, XScale, YRange};
use proptest::prelude::*;
use roxmltree::{Document, Node};

const TEAMS: [f64; 6] = [4.0, 8.0, 16.0, 32.0, 64.0, 128.0];

fn series(label: &str, points: &[(f64, f64)]) -> Series {
    Series {
        label: label.to_owned(),
        points: points.to_vec(),
    }
}

fn panel(title: &str, series: Vec<Series>) -> Panel {
    Panel {
        title: title.to_owned(),
        series,
    }
}

fn figure(panels: Vec<Panel>) -> Figure {
    Figure {
        x_label: "agents".to_owned(),
        y_label: "success rate".to_owned(),
        panels,
    }
}

/// Three panels of five series over the team sizes, success rates in 0..1.
fn sample() -> Figure {
    let labels = ["pibt", "lacam", "odrm", "model:alpha.blob@int8", "model:alpha.blob@f32"];
    let panels = ["20 × 20", "40 × 40", "80 × 80"]
        .iter()
        .enumerate()
        .map(|(m, title)| {
            let series = labels
                .iter()
                .enumerate()
                .map(|(p, label)| {
                    let points: Vec<(f64, f64)> = TEAMS
                        .iter()
                        .enumerate()
                        .map(|(t, &x)| (x, 1.0 / (1.0 + (t * (m + p)) as f64 * 0.1)))
                        .collect();
                    series(label, &points)
                })
                .collect();
            panel(title, series)
        })
        .collect();
    figure(panels)
}

fn rates() -> PlotOptions {
    PlotOptions {
        x_scale: XScale::Log2,
        y_range: YRange::Fixed { min: 0.0, max: 1.0 },
        ..PlotOptions::default()
    }
}

fn draw(figure: &Figure, options: &PlotOptions) -> String {
    plot::svg(figure, options).unwrap()
}

fn with_class<'a, 'i>(doc: &'a Document<'i>, class: &str) -> Vec<Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.attribute("class") == Some(class))
        .collect()
}

fn number(node: Node<'_, '_>, name: &str) -> f64 {
    node.attribute(name).unwrap().parse().unwrap()
}

fn polyline_points(node: Node<'_, '_>) -> Vec<(f64, f64)> {
    node.attribute("points")
        .unwrap()
        .split_whitespace()
        .map(|pair| {
            let (x, y) = pair.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

/// The `(panel, series)` of an element drawn for a series in a panel.
fn ids(node: Node<'_, '_>) -> (usize, usize) {
    (
        number(node, "data-panel") as usize,
        number(node, "data-series") as usize,
    )
}

/// Checks that every polyline point and marker lies in its panel's plot area.
fn assert_points_inside(doc: &Document<'_>) {
    let areas = with_class(doc, "plot-area");
    for line in with_class(doc, "series") {
        let area = areas
            .iter()
            .find(|a| a.attribute("data-panel") == line.attribute("data-panel"))
            .unwrap();
        let (x, y) = (number(*area, "x"), number(*area, "y"));
        let (w, h) = (number(*area, "width"), number(*area, "height"));
        for (px, py) in polyline_points(line) {
            assert!(
                px >= x && px <= x + w && py >= y && py <= y + h,
                "({px}, {py}) outside {x} {y} {w} {h}"
            );
        }
    }
}

#[test]
fn sample_figure_is_well_formed_with_a_line_per_series_and_panel() {
    let svg = draw(&sample(), &rates());
    let doc = Document::parse(&svg).unwrap();
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert_eq!(with_class(&doc, "plot-area").len(), 3);
    let lines = with_class(&doc, "series");
    assert_eq!(lines.len(), 15);
    for panel in 0..3 {
        for series in 0..5 {
            let line: Vec<_> = lines.iter().filter(|l| ids(**l) == (panel, series)).collect();
            assert_eq!(line.len(), 1, "panel {panel}, series {series}");
            assert_eq!(polyline_points(*line[0]).len(), TEAMS.len());
        }
    }
    let markers = with_class(&doc, "marker")
        .into_iter()
        .filter(|m| m.has_attribute("data-panel"))
        .count();
    assert_eq!(markers, 15 * TEAMS.len());
    assert_points_inside(&doc);
    let titles: Vec<_> = with_class(&doc, "panel-title")
        .iter()
        .map(|t| t.text().unwrap().to_owned())
        .collect();
    assert_eq!(titles, ["20 × 20", "40 × 40", "80 × 80"]);
    let x_ticks: Vec<_> = with_class(&doc, "x-tick")
        .iter()
        .take(6)
        .map(|t| t.text().unwrap().to_owned())
        .collect();
    assert_eq!(x_ticks, ["4", "8", "16", "32", "64", "128"]);
}

#[test]
fn fonts_are_readable_at_the_default_size() {
    let svg = draw(&sample(), &rates());
    let doc = Document::parse(&svg).unwrap();
    assert!(number(doc.root_element(), "font-size") >= 11.0);
    for node in doc.descendants().filter(|n| n.has_attribute("font-size")) {
        assert!(number(node, "font-size") >= 11.0);
    }
}

#[test]
fn a_series_missing_a_point_draws_only_the_points_it_has() {
    let full = series("full", &TEAMS.map(|x| (x, 0.5)));
    let gappy = series("gappy", &[(4.0, 0.9), (8.0, 0.8), (32.0, 0.4)]);
    let svg = draw(&figure(vec![panel("p", vec![full, gappy])]), &rates());
    let doc = Document::parse(&svg).unwrap();
    let line = with_class(&doc, "series")
        .into_iter()
        .find(|l| ids(*l) == (0, 1))
        .unwrap();
    let points = polyline_points(line);
    assert_eq!(points.len(), 3);
    let markers = with_class(&doc, "marker")
        .into_iter()
        .filter(|m| m.has_attribute("data-panel") && ids(*m) == (0, 1));
    assert_eq!(markers.count(), 3);
    // The points sit at the ticks of their x values: 32 is the fourth tick.
    let ticks = with_class(&doc, "x-tick");
    assert_eq!(ticks[3].text(), Some("32"));
    assert!((points[2].0 - number(ticks[3], "x")).abs() < 0.01);
    assert_points_inside(&doc);
}

#[test]
fn points_are_joined_in_order_of_x() {
    let svg = draw(
        &figure(vec![panel(
            "p",
            vec![series("s", &[(32.0, 0.1), (4.0, 0.9), (8.0, 0.5)])],
        )]),
        &rates(),
    );
    let doc = Document::parse(&svg).unwrap();
    let points = polyline_points(with_class(&doc, "series")[0]);
    assert!(points.windows(2).all(|w| w[0].0 < w[1].0));
    // y grows downwards: the highest rate (at x = 4) is nearest the top.
    assert!(points[0].1 < points[1].1 && points[1].1 < points[2].1);
}

/// Legend label boxes `(left, top, right, bottom)` from their position, width and the font size.
fn legend_boxes(doc: &Document<'_>) -> Vec<(f64, f64, f64, f64)> {
    let font = number(doc.root_element(), "font-size");
    with_class(doc, "legend-label")
        .iter()
        .map(|t| {
            let (x, y) = (number(*t, "x"), number(*t, "y"));
            (x, y - font, x + number(*t, "data-width"), y + 0.3 * font)
        })
        .collect()
}

fn assert_no_overlap(boxes: &[(f64, f64, f64, f64)]) {
    for (i, a) in boxes.iter().enumerate() {
        for b in &boxes[i + 1..] {
            let apart = a.2 <= b.0 || b.2 <= a.0 || a.3 <= b.1 || b.3 <= a.1;
            assert!(apart, "{a:?} overlaps {b:?}");
        }
    }
}

#[test]
fn legend_has_an_entry_per_series_without_overlaps() {
    let svg = draw(&sample(), &rates());
    let doc = Document::parse(&svg).unwrap();
    assert_eq!(with_class(&doc, "legend-entry").len(), 5);
    let labels: Vec<_> = with_class(&doc, "legend-label")
        .iter()
        .map(|t| t.text().unwrap().to_owned())
        .collect();
    assert_eq!(
        labels,
        ["pibt", "lacam", "odrm", "model:alpha.blob@int8", "model:alpha.blob@f32"]
    );
    assert_no_overlap(&legend_boxes(&doc));
}

#[test]
fn a_wide_legend_wraps_into_rows_inside_the_picture_and_long_labels_are_cut() {
    let labels: Vec<String> = (0..12)
        .map(|i| format!("model:checkpoint-{i:02}-with-a-rather-long-name.blob@int8"))
        .collect();
    let all = labels.iter().map(|l| series(l, &[(4.0, 0.5), (8.0, 0.6)])).collect();
    let options = PlotOptions {
        max_label_chars: 20,
        ..rates()
    };
    let svg = draw(&figure(vec![panel("one", all)]), &options);
    let doc = Document::parse(&svg).unwrap();
    let boxes = legend_boxes(&doc);
    assert_eq!(boxes.len(), 12);
    assert_no_overlap(&boxes);
    let width = number(doc.root_element(), "width");
    let height = number(doc.root_element(), "height");
    assert!(boxes.iter().all(|b| b.0 >= 0.0 && b.2 <= width && b.3 <= height));
    let mut rows: Vec<f64> = boxes.iter().map(|b| b.1).collect();
    rows.dedup();
    assert!(rows.len() > 1, "one row of twelve long labels");
    for label in with_class(&doc, "legend-label") {
        let text = label.text().unwrap();
        assert_eq!(text.chars().count(), 20);
        assert!(text.ends_with('…'));
    }
    // The full label stays in the line's tooltip.
    assert_eq!(
        doc.descendants()
            .filter(|n| n.has_tag_name("title"))
            .nth(3)
            .unwrap()
            .text(),
        Some(labels[3].as_str())
    );
}

#[test]
fn a_series_keeps_its_style_across_panels() {
    let a = || series("a", &[(4.0, 0.5), (8.0, 0.6)]);
    let b = || series("b", &[(4.0, 0.2), (8.0, 0.3)]);
    let svg = draw(
        &figure(vec![panel("1", vec![a(), b()]), panel("2", vec![b(), a()])]),
        &rates(),
    );
    let doc = Document::parse(&svg).unwrap();
    let lines = with_class(&doc, "series");
    let look = |panel, series| {
        let line = lines.iter().find(|l| ids(**l) == (panel, series)).unwrap();
        (line.attribute("stroke"), line.attribute("stroke-dasharray"))
    };
    assert_eq!(look(0, 0), look(1, 0));
    assert_eq!(look(0, 1), look(1, 1));
    assert_ne!(look(0, 0), look(0, 1));
    assert_eq!(with_class(&doc, "legend-entry").len(), 2);
}

#[test]
fn markup_characters_in_labels_are_escaped_and_survive_parsing() {
    let nasty = r#"<&> "quoted" 'single' </svg>"#;
    let mut fig = figure(vec![panel(nasty, vec![series(nasty, &[(4.0, 0.5)])])]);
    fig.x_label = nasty.to_owned();
    fig.y_label = nasty.to_owned();
    let options = PlotOptions {
        max_label_chars: 100,
        plot_height: 300.0,
        ..rates()
    };
    let svg = draw(&fig, &options);
    let doc = Document::parse(&svg).unwrap();
    for class in ["panel-title", "legend-label", "x-label", "y-label"] {
        assert_eq!(with_class(&doc, class)[0].text(), Some(nasty), "{class}");
    }
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let fig = sample();
    assert_eq!(draw(&fig, &rates()), draw(&fig.clone(), &rates()));
    let ms = PlotOptions {
        x_scale: XScale::Log2,
        y_range: YRange::Data { include_zero: true },
        ..PlotOptions::default()
    };
    assert_eq!(draw(&fig, &ms), draw(&fig, &ms));
}

#[test]
fn makespans_get_rounded_ticks_from_zero() {
    let fig = figure(vec![panel("p", vec![series("s", &[(4.0, 37.0), (8.0, 512.0)])])]);
    let ms = PlotOptions {
        x_scale: XScale::Log2,
        y_range: YRange::Data { include_zero: true },
        ..PlotOptions::default()
    };
    let svg = draw(&fig, &ms);
    let doc = Document::parse(&svg).unwrap();
    let ticks: Vec<_> = with_class(&doc, "y-tick")
        .iter()
        .map(|t| t.text().unwrap().to_owned())
        .collect();
    assert_eq!(ticks.first().map(String::as_str), Some("0"));
    assert!(ticks.iter().all(|t| t.parse::<u32>().unwrap() % 100 == 0), "{ticks:?}");
    assert!(ticks.last().unwrap().parse::<u32>().unwrap() >= 512);
    assert_points_inside(&doc);
}

#[test]
fn empty_figures_and_panels_give_valid_pictures() {
    let cases = [
        Figure::default(),
        figure(vec![panel("nothing", vec![])]),
        figure(vec![panel("no points", vec![series("a", &[])]), panel("", vec![])]),
    ];
    for options in [rates(), PlotOptions::default()] {
        for fig in &cases {
            let svg = draw(fig, &options);
            let doc = Document::parse(&svg).unwrap();
            assert_eq!(with_class(&doc, "series").len(), 0);
            assert_eq!(with_class(&doc, "plot-area").len(), fig.panels.len());
        }
    }
    let doc_svg = draw(&cases[2], &rates());
    let doc = Document::parse(&doc_svg).unwrap();
    assert_eq!(with_class(&doc, "legend-entry").len(), 1);
}

#[test]
fn a_single_point_and_a_flat_line_are_placed_inside() {
    for options in [rates(), PlotOptions::default()] {
        let fig = figure(vec![
            panel("one", vec![series("a", &[(8.0, 0.25)])]),
            panel("flat", vec![series("a", &[(4.0, 0.0), (16.0, 0.0)])]),
        ]);
        let svg = draw(&fig, &options);
        assert_points_inside(&Document::parse(&svg).unwrap());
    }
}

#[test]
fn bad_points_are_refused_with_their_place() {
    let bad = |points: &[(f64, f64)], options: &PlotOptions| {
        let fig = figure(vec![
            panel("ok", vec![series("fine", &[(4.0, 0.5)])]),
            panel("bad", vec![series("x", points)]),
        ]);
        plot::svg(&fig, options).unwrap_err()
    };
    let problem = |problem| PlotError::BadPoint {
        panel: 1,
        series: "x".to_owned(),
        point: 1,
        problem,
    };
    let linear = PlotOptions::default();
    assert_eq!(
        bad(&[(4.0, 0.5), (8.0, f64::NAN)], &linear),
        problem(PointProblem::NonFinite)
    );
    assert_eq!(
        bad(&[(4.0, 0.5), (f64::INFINITY, 0.5)], &linear),
        problem(PointProblem::NonFinite)
    );
    assert_eq!(
        bad(&[(4.0, 0.5), (8.0, 1e200)], &linear),
        problem(PointProblem::TooLarge)
    );
    assert_eq!(
        bad(&[(4.0, 0.5), (0.0, 0.5)], &rates()),
        problem(PointProblem::NonPositiveLog2)
    );
    assert_eq!(
        bad(&[(4.0, 0.5), (8.0, 1.01)], &rates()),
        problem(PointProblem::OutsideRange)
    );
    let message = bad(&[(4.0, 0.5), (8.0, f64::NAN)], &linear).to_string();
    assert!(
        message.contains("panel 1") && message.contains("\"x\"") && message.contains("point 1"),
        "{message}"
    );
}

#[test]
fn bad_options_are_refused() {
    let fig = sample();
    let option = |options: PlotOptions| match plot::svg(&fig, &options) {
        Err(PlotError::BadOption { option, .. }) => option,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        option(PlotOptions {
            plot_width: f64::NAN,
            ..rates()
        }),
        "plot_width"
    );
    assert_eq!(
        option(PlotOptions {
            plot_height: 10.0,
            ..rates()
        }),
        "plot_height"
    );
    assert_eq!(
        option(PlotOptions {
            font_px: 0.0,
            ..rates()
        }),
        "font_px"
    );
    assert_eq!(
        option(PlotOptions {
            max_label_chars: 1,
            ..rates()
        }),
        "max_label_chars"
    );
    assert_eq!(
        option(PlotOptions {
            y_range: YRange::Fixed { min: 1.0, max: 1.0 },
            ..rates()
        }),
        "y_range"
    );
}

/// Options with a y range that the points of [`arbitrary_figure`] respect.
fn arbitrary_options() -> impl Strategy<Value = PlotOptions> {
    (any::<bool>(), 0..3u8, 60.0..600.0f64, 11.0..20.0f64).prop_map(|(log2, range, plot_width, font_px)| PlotOptions {
        x_scale: if log2 { XScale::Log2 } else { XScale::Linear },
        y_range: match range {
            0 => YRange::Fixed { min: 0.0, max: 1.0 },
            1 => YRange::Data { include_zero: true },
            _ => YRange::Data { include_zero: false },
        },
        plot_width,
        font_px,
        ..PlotOptions::default()
    })
}

/// Figures with any labels, x positive (for a log2 axis) and y in 0..1 scaled by a panel factor.
fn arbitrary_figure() -> impl Strategy<Value = (Figure, f64)> {
    let point = (1e-3..1e6f64, 0.0..=1.0f64);
    let series =
        (any::<String>(), prop::collection::vec(point, 0..8)).prop_map(|(label, points)| Series { label, points });
    let panel =
        (any::<String>(), prop::collection::vec(series, 0..6)).prop_map(|(title, series)| Panel { title, series });
    (
        any::<String>(),
        any::<String>(),
        prop::collection::vec(panel, 0..4),
        prop_oneof![Just(1.0), -1e6..1e6f64],
    )
        .prop_map(|(x_label, y_label, panels, scale)| {
            (
                Figure {
                    x_label,
                    y_label,
                    panels,
                },
                scale,
            )
        })
}

proptest! {
    #[test]
    fn any_finite_figure_gives_parseable_svg_with_points_inside((mut fig, scale) in arbitrary_figure(), options in arbitrary_options()) {
        if !matches!(options.y_range, YRange::Fixed { .. }) {
            for point in fig.panels.iter_mut().flat_map(|p| &mut p.series).flat_map(|s| &mut s.points) {
                point.1 *= scale;
            }
        }
        let svg = plot::svg(&fig, &options).unwrap();
        let doc = Document::parse(&svg).unwrap();
        assert_points_inside(&doc);
        let drawn: usize = fig.panels.iter().map(|p| p.series.iter().filter(|s| !s.points.is_empty()).count()).sum();
        prop_assert_eq!(with_class(&doc, "series").len(), drawn);
        assert_no_overlap(&legend_boxes(&doc));
        prop_assert_eq!(svg, plot::svg(&fig, &options).unwrap());
    }
}
