//! The raster plotting library, checked pixel by pixel: line charts and the maze drawing.

use augur::plot::canvas::{Canvas, Rect, Rgb};
use augur::plot::chart::{LineChart, PALETTE};
use augur::plot::font::{GLYPHS, glyph};
use augur::plot::maze::{FLOOR, MazeGrid, SUCCESS, Trajectory, WALL, draw_maze};

fn count(c: &Canvas, color: Rgb, keep: impl Fn(i32, i32) -> bool) -> usize {
    let mut n = 0;
    for y in 0..c.height() as i32 {
        for x in 0..c.width() as i32 {
            if c.get(x, y) == Some(color) && keep(x, y) {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn a_known_series_lands_where_expected_and_nowhere_outside_the_plot_area() {
    let mut chart = LineChart::new("y = x", "step", "value");
    chart.width = 400;
    chart.height = 300;
    chart.add("y=x", (0..=10).map(|i| (i as f64, i as f64)).collect());
    let (c, layout) = chart.render();
    let color = PALETTE[0];
    let plot = layout.plot;
    let legend = layout.legend.expect("a legend");
    assert!(plot.x0 > 0 && plot.x1 < 400 && plot.y0 > 0 && plot.y1 < 300, "{plot:?}");
    assert!(legend.x0 >= plot.x1, "legend right of the plot area: {legend:?} {plot:?}");

    // On the line: every data point's pixel, and the midpoints between them.
    for i in 0..20 {
        let v = i as f64 / 2.0;
        let (px, py) = layout.to_pixel(v, v).unwrap();
        assert_eq!(c.get(px.floor() as i32, py.floor() as i32), Some(color), "at ({v}, {v}) -> ({px}, {py})");
    }
    // y = x runs from bottom-left to top-right.
    let (x0, y0) = layout.to_pixel(0.0, 0.0).unwrap();
    let (x1, y1) = layout.to_pixel(10.0, 10.0).unwrap();
    assert!(x1 > x0 && y1 < y0);
    // Off the line: the pixel at (2, 8) (top-left of the plot) is not the series colour.
    let (qx, qy) = layout.to_pixel(2.0, 8.0).unwrap();
    assert_ne!(c.get(qx as i32, qy as i32), Some(color));
    // Nothing of that colour outside the plot area, except the legend's sample line.
    let outside = count(&c, color, |x, y| !plot.contains(x, y) && !legend.contains(x, y));
    assert_eq!(outside, 0);
    assert!(count(&c, color, |x, y| legend.contains(x, y)) > 10, "legend sample line");
    // A thin diagonal: between 1 and 3 coloured pixels per column inside the plot.
    let inside = count(&c, color, |x, y| plot.contains(x, y));
    assert!(inside >= plot.width() as usize && inside <= 4 * plot.width() as usize, "{inside}");
}

#[test]
fn data_beyond_a_fixed_range_is_clipped_to_the_plot_area() {
    let mut chart = LineChart::new("", "", "");
    chart.width = 300;
    chart.height = 200;
    chart.y_range = Some((0.0, 1.0));
    chart.add("spiky", vec![(0.0, 0.5), (1.0, 50.0), (2.0, -50.0), (3.0, 0.5), (4.0, f64::NAN), (5.0, 0.5)]);
    chart.series[0].in_legend = false;
    let (c, layout) = chart.render();
    assert!(layout.legend.is_none());
    let plot = layout.plot;
    assert_eq!(count(&c, PALETTE[0], |x, y| !plot.contains(x, y)), 0);
    // The spike reaches the top and bottom rows of the plot area.
    assert!(count(&c, PALETTE[0], |_, y| y == plot.y0) > 0);
    assert!(count(&c, PALETTE[0], |_, y| y == plot.y1 - 1) > 0);
}

#[test]
fn log_axis_spaces_decades_evenly() {
    let mut chart = LineChart::new("", "", "");
    chart.log_y = true;
    chart.add("decay", vec![(0.0, 100.0), (1.0, 10.0), (2.0, 1.0), (3.0, 0.1), (4.0, 0.0)]);
    let (c, layout) = chart.render();
    let ys: Vec<f64> = [100.0, 10.0, 1.0, 0.1].iter().map(|&v| layout.to_pixel(0.0, v).unwrap().1).collect();
    let gaps: Vec<f64> = ys.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.iter().all(|g| (g - gaps[0]).abs() < 1e-6 && *g > 10.0), "{gaps:?}");
    assert!(layout.to_pixel(4.0, 0.0).is_none(), "0 is not drawable on a log axis");
    // The 0.0 point is left out: the line ends at x = 3.
    let (x3, _) = layout.to_pixel(3.0, 0.1).unwrap();
    assert_eq!(count(&c, PALETTE[0], |x, y| layout.plot.contains(x, y) && x > x3 as i32 + 2), 0);
}

#[test]
fn every_printable_glyph_is_drawn_and_distinct() {
    for ch in '!'..='~' {
        assert!(glyph(ch).iter().any(|&r| r != 0), "{ch:?} is blank");
        assert!(glyph(ch).iter().all(|&r| r < 32), "{ch:?} wider than 5");
    }
    for (a, ga) in GLYPHS.iter().enumerate() {
        for (b, gb) in GLYPHS.iter().enumerate().skip(a + 1) {
            assert_ne!(ga, gb, "{:?} and {:?} look the same", (a as u8 + 32) as char, (b as u8 + 32) as char);
        }
    }
    let mut c = Canvas::new(40, 12, Rgb::WHITE);
    c.text(2, 2, "0l", Rgb::BLACK, 1);
    assert!(count(&c, Rgb::BLACK, |_, _| true) > 15);
    assert_eq!(count(&c, Rgb::BLACK, |x, y| !Rect::new(2, 2, 13, 9).contains(x, y)), 0);
}

/// D4RL's HARDEST_MAZE_TEST (antmaze-large), row 0 first (as plugins/envs/antmaze/src/maze.rs
/// holds it; the host reads mazes from env specs, so the test keeps its own copy).
const LARGE: [&str; 9] = [
    "############",
    "#R...#.....#",
    "#.##.#.#.#.#",
    "#......#...#",
    "#.####.###.#",
    "#..#.#.....#",
    "##.#.#.#.###",
    "#..#...#.E.#",
    "############",
];
#[test]
fn the_maze_drawing_has_walls_at_wall_cells_and_paths_in_the_d4rl_frame() {
    let maze = MazeGrid::parse(&LARGE, 4.0).unwrap();
    assert_eq!((maze.rows(), maze.cols(), maze.reset_cell(), maze.goal_cells()), (9, 12, (1, 1), &[(7, 9)][..]));
    // D4RL: x = 4j - 4, y = 4i - 4.
    for (i, j) in [(1, 1), (7, 9), (3, 4)] {
        assert_eq!(maze.cell_to_xy(i, j), (4.0 * j as f64 - 4.0, 4.0 * i as f64 - 4.0));
    }
    // A path from the start east along row 1 to (1, 4), then north (+y) down column 4 to (3, 4).
    let path: Vec<(f64, f64)> = (0..=12).map(|k| (k as f64, 0.0)).chain((1..=8).map(|k| (12.0, k as f64))).collect();
    let goal = maze.cell_to_xy(7, 9);
    let trajs = [Trajectory { path, goal: Some(goal), success: true }];
    let mut c = Canvas::new(700, 600, Rgb::WHITE);
    let view = draw_maze(&mut c, Rect::new(0, 0, 700, 600), &maze, &trajs, Some(0.5), "large");
    let on_path = |i: usize, j: usize| matches!((i, j), (1, 1..=4) | (2..=3, 4));
    for i in 0..9 {
        for j in 0..12 {
            let r = view.cell_rect(&maze, i, j);
            let (cx, cy) = ((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2);
            // A point off-centre, clear of the path and the markers.
            let probe = c.get(r.x0 + r.width() / 5, r.y0 + r.height() / 5).unwrap();
            if maze.is_wall(i, j) {
                assert_eq!(c.get(cx, cy), Some(WALL), "wall cell ({i}, {j}) centre");
                assert_eq!(probe, WALL, "wall cell ({i}, {j})");
            } else {
                assert_eq!(probe, FLOOR, "free cell ({i}, {j})");
                if !on_path(i, j) && (i, j) != (7, 9) {
                    assert_eq!(c.get(cx, cy), Some(FLOOR), "free cell ({i}, {j}) centre");
                }
            }
        }
    }
    // +y is up: the start row 1 is below the goal row 7.
    assert!(view.cell_rect(&maze, 1, 1).y0 > view.cell_rect(&maze, 7, 9).y0);
    // The path is drawn (translucent success colour) at the centre of cell (1, 3), x = 8, y = 0.
    let (px, py) = view.to_pixel(8.0, 0.0);
    let p = c.get(px as i32, py as i32).unwrap();
    assert_eq!(p, SUCCESS.over(FLOOR, 0.7), "{p:?}");
    // Wall pixels appear only inside the grid (plus the legend swatches, which are other colours).
    let grid = view.area;
    assert_eq!(count(&c, WALL, |x, y| !grid.contains(x, y)), 0);
    assert_eq!(grid.width() * 9, grid.height() * 12, "square cells: {grid:?}");
}
