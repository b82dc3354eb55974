//! The figures (src/plot, drawn with plotters): a line chart and the maze figure rendered as PNG
//! and as SVG, checked in the SVG's elements and the PNG's pixels.

use crate::support::built_plugin;
use augur::plot::chart::{LineChart, PALETTE, Rgb, Series};
use augur::plot::maze::{FLOOR, MazeGrid, SUCCESS, Trajectory, WALL};
use augur::plot::output::{Figure, Format, render};
use augur::plugin_host::{EnvInstance, Registry};

/// Decodes a PNG into (width, height, RGB pixels).
fn decode(bytes: &[u8]) -> (u32, u32, Vec<Rgb>) {
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    (info.width, info.height, buf[..info.buffer_size()].chunks(3).map(|p| Rgb(p[0], p[1], p[2])).collect())
}

fn hex(c: Rgb) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

fn svg_text(bytes: Vec<u8>) -> String {
    let text = String::from_utf8(bytes).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"), "{}", &text[..200.min(text.len())]);
    text
}

fn chart() -> LineChart {
    let mut c = LineChart::new("Training losses", "step", "loss");
    c.add("encoder/loss", (1..=50).map(|s| (s as f64, 2.0 / s as f64)).collect());
    c.add("policy/action_loss", (1..=50).map(|s| (s as f64, 1.0 / (s as f64).sqrt())).collect());
    c
}

#[test]
fn a_chart_has_its_title_axis_labels_legend_and_lines_in_both_formats() {
    let c = chart();
    let svg = svg_text(render(&Figure::Chart(&c), Format::Svg).unwrap());
    for text in ["Training losses", "step", "loss", "encoder/loss", "policy/action_loss"] {
        assert!(svg.contains(&format!("\n{text}\n")), "no text {text:?} in the SVG");
    }
    for color in [PALETTE[0], PALETTE[1]] {
        assert!(svg.contains(&format!("stroke=\"{}\"", hex(color))), "no line in {}", hex(color));
    }
    assert!(!svg.contains(&hex(PALETTE[2])), "a third colour without a third series");
    let (w, h, px) = decode(&render(&Figure::Chart(&c), Format::Png).unwrap());
    assert_eq!((w, h), (800, 500));
    assert!(px.contains(&PALETTE[0]) && px.contains(&PALETTE[1]) && !px.contains(&PALETTE[2]));
    // Text is rasterised with a TrueType font: anti-aliased, so grey levels between ink and paper.
    let greys = px.iter().filter(|p| p.0 == p.1 && p.1 == p.2 && p.0 > 40 && p.0 < 200).count();
    assert!(greys > 200, "{greys} anti-aliased text pixels");
}

#[test]
fn log_axes_skip_non_positive_values_and_bands_are_shaded() {
    let mut c = chart();
    c.log_y = true;
    c.series[0].points.push((51.0, 0.0));
    c.series[0].points.push((52.0, f64::NAN));
    let svg = svg_text(render(&Figure::Chart(&c), Format::Svg).unwrap());
    assert!(svg.contains("encoder/loss"));
    let mut e = LineChart::new("Evaluation", "step", "score");
    let mut s =
        Series::new("eval/score (± std)", vec![(0.0, 10.0), (10.0, 40.0), (20.0, 70.0)], PALETTE[0]).with_dots();
    s.band = vec![(0.0, 5.0, 15.0), (10.0, 30.0, 50.0), (20.0, 60.0, 80.0)];
    e.series.push(s);
    let svg = svg_text(render(&Figure::Chart(&e), Format::Svg).unwrap());
    assert!(svg.contains("<polygon"), "the ± std band");
    assert!(svg.contains("<circle"), "dots at the evaluations");
    // An empty chart still draws (axes, title), it does not fail.
    let empty = LineChart::new("Nothing yet", "step", "loss");
    assert!(render(&Figure::Chart(&empty), Format::Png).is_ok());
}

/// The maze of `antmaze-large-play-v2` as the env plugin's spec gives it (D4RL's
/// HARDEST_MAZE_TEST, row 0 first): what `augur plot` reads from a run's env spec.
fn large_maze() -> Vec<String> {
    let reg = Registry::from_files(&[built_plugin("libaugur_env_antmaze.so")]).unwrap();
    let env = EnvInstance::create(reg.env("antmaze-large-play-v2").unwrap(), &serde_json::json!({})).unwrap();
    let rows = env.spec().extra["maze"].as_array().expect("the spec's extra.maze").clone();
    rows.iter().map(|r| r.as_str().unwrap().to_string()).collect()
}

#[test]
fn the_maze_figure_draws_every_wall_cell_as_a_square_in_the_d4rl_frame() {
    let maze = MazeGrid::parse(&large_maze(), 4.0).unwrap();
    assert_eq!((maze.rows(), maze.cols(), maze.reset_cell(), maze.goal_cells()), (9, 12, (1, 1), &[(7, 9)][..]));
    // D4RL: x = 4j - 4, y = 4i - 4.
    for (i, j) in [(1, 1), (7, 9), (3, 4)] {
        assert_eq!(maze.cell_to_xy(i, j), (4.0 * j as f64 - 4.0, 4.0 * i as f64 - 4.0));
    }
    let path: Vec<(f64, f64)> = (0..=12).map(|k| (k as f64, 0.0)).chain((1..=8).map(|k| (12.0, k as f64))).collect();
    let trajs = [Trajectory { path, goal: Some(maze.cell_to_xy(7, 9)), success: true }];
    let distance = LineChart::new("Distance to goal", "timestep", "distance (m)");
    let fig = Figure::Trajectories {
        grid: &maze,
        trajectories: &trajs,
        goal_radius: Some(0.5),
        title: "large".into(),
        distance: &distance,
    };
    let svg = svg_text(render(&fig, Format::Svg).unwrap());
    let walls: Vec<(i64, i64, i64, i64)> = svg
        .lines()
        .filter(|l| l.starts_with("<rect") && l.contains(&format!("fill=\"{}\"", hex(WALL))))
        .map(|l| {
            let num = |k: &str| -> i64 {
                let at = l.find(&format!(" {k}=\"")).unwrap() + k.len() + 3;
                l[at..].split('"').next().unwrap().parse().unwrap()
            };
            (num("x"), num("y"), num("width"), num("height"))
        })
        .collect();
    let wall_cells = (0..9).flat_map(|i| (0..12).map(move |j| (i, j))).filter(|&(i, j)| maze.is_wall(i, j)).count();
    assert_eq!(walls.len(), wall_cells, "one rectangle per wall cell");
    for &(_, _, w, h) in &walls {
        assert!((w - h).abs() <= 2, "square cells: {w} × {h}");
    }
    // +y is up: the top row of the grid (row 8, all wall) is drawn above row 0.
    let top = walls.iter().map(|r| r.1).min().unwrap();
    let bottom = walls.iter().map(|r| r.1).max().unwrap();
    assert!(bottom - top > 7 * walls[0].3, "{top}..{bottom}");
    assert!(svg.contains(&format!("stroke=\"{}\"", hex(SUCCESS))), "the successful path");
    assert!(svg.contains(&format!("fill=\"{}\"", hex(FLOOR))), "the floor");
    let (w, h, px) = decode(&render(&fig, Format::Png).unwrap());
    assert_eq!((w, h), (1400, 660));
    assert!(px.contains(&WALL) && px.contains(&FLOOR));
}
