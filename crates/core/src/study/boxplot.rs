//! The paper's figure: per case, one box of normalised makespan per method.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::register_font;

use super::csv::StudyError;
use super::record::EpisodeRecord;
use super::summary::{method_order, quantile_sorted};

/// Our own family name, not plotters' default "sans-serif": every text style is then set
/// here, and a text drawn with a default style fails at once (in the tests too) instead of
/// depending on what else registered a font.
const FAMILY: &str = "tandem-sans";

/// Where a sans-serif TTF usually is (Debian/Ubuntu, Arch, Fedora, macOS, Windows); the
/// environment variable `TANDEM_FONT` names one to try first.
const FONT_PATHS: [&str; 6] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// Loads and registers a font once per process; false if none was found, and then the plot
/// is drawn without text. The bytes are leaked because plotters' `ab_glyph` backend keeps a
/// `&'static` reference; that is one font file for the life of the process.
fn font_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        let from_env = std::env::var("TANDEM_FONT").ok();
        from_env
            .as_deref()
            .into_iter()
            .chain(FONT_PATHS)
            .any(|p| match std::fs::read(p) {
                Ok(bytes) => {
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    register_font(FAMILY, FontStyle::Normal, bytes).is_ok()
                }
                Err(_) => false,
            })
    })
}

/// Width of one method's slot on the x axis.
const SLOT: i32 = 100;

/// Tableau 10: distinct, print-friendly; method `i` gets colour `i mod 10` in every panel.
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A box as matplotlib draws it: quartiles by linear interpolation, whiskers at the most
/// extreme values within 1.5 IQR of the box, everything beyond them an outlier.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxStats {
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub whisker_low: f64,
    pub whisker_high: f64,
    pub outliers: Vec<f64>,
}

impl BoxStats {
    /// `values` non-empty, any order.
    pub fn of(values: &[f64]) -> BoxStats {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let q1 = quantile_sorted(&sorted, 0.25);
        let q3 = quantile_sorted(&sorted, 0.75);
        let (fence_low, fence_high) = (q1 - 1.5 * (q3 - q1), q3 + 1.5 * (q3 - q1));
        let inside = || {
            sorted
                .iter()
                .copied()
                .filter(|v| (fence_low..=fence_high).contains(v))
        };
        BoxStats {
            q1,
            median: quantile_sorted(&sorted, 0.5),
            q3,
            // The quartiles lie between data points inside the fences, so both exist.
            whisker_low: inside().next().unwrap_or(q1),
            whisker_high: inside().next_back().unwrap_or(q3),
            outliers: sorted
                .iter()
                .copied()
                .filter(|v| !(fence_low..=fence_high).contains(v))
                .collect(),
        }
    }
}

/// Draws a PNG box plot of `normalized_makespan`: one panel per case ("case N"), at most four
/// to a row, one box per method in [`method_order`] of `methods` (a listed method with no
/// episodes in a case leaves its slot empty, so a method is in the same place in every
/// panel). All panels share the y axis so that cases can be compared. Without a font
/// (see `FONT_PATHS`) the plot is drawn all the same, without text.
pub fn draw_boxplot(
    path: &Path,
    records: &[EpisodeRecord],
    methods: &[String],
) -> Result<(), StudyError> {
    draw(path, records, methods, font_registered())
}

fn draw(
    path: &Path,
    records: &[EpisodeRecord],
    methods: &[String],
    text: bool,
) -> Result<(), StudyError> {
    let fail = |message: String| StudyError::Plot {
        path: path.to_path_buf(),
        message,
    };
    let plot_err = |e: DrawingAreaErrorKind<_>| fail(e.to_string());
    let mut cases: BTreeMap<u8, BTreeMap<&str, Vec<f64>>> = BTreeMap::new();
    for r in records {
        cases
            .entry(r.key.case)
            .or_default()
            .entry(r.key.method.as_str())
            .or_default()
            .push(r.normalized_makespan);
    }
    if cases.is_empty() {
        return Err(fail("no episodes".to_string()));
    }
    if let Some(r) = records.iter().find(|r| !r.normalized_makespan.is_finite()) {
        return Err(fail(format!(
            "normalized_makespan {} in case {} method {}",
            r.normalized_makespan, r.key.case, r.key.method
        )));
    }
    let order = method_order(methods, records.iter().map(|r| r.key.method.as_str()));

    let (mut lo, mut hi) = records
        .iter()
        .map(|r| r.normalized_makespan)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    let pad = ((hi - lo) * 0.05).max(0.01);
    lo -= pad;
    hi += pad;

    let columns = cases.len().min(4);
    let rows = cases.len().div_ceil(columns);
    // Wide enough for the method names under their boxes.
    let panel_width = (80 * order.len() as u32 + 110).max(320);
    let panel_height = 360;
    let root = BitMapBackend::new(
        path,
        (columns as u32 * panel_width, rows as u32 * panel_height),
    )
    .into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;

    let panels = root.split_evenly((rows, columns));
    for (i, (panel, (case, by_method))) in panels.iter().zip(&cases).enumerate() {
        let mut builder = ChartBuilder::on(panel);
        builder.margin(12);
        if text {
            builder
                .caption(format!("case {case}"), (FAMILY, 22))
                .x_label_area_size(30)
                .y_label_area_size(if i % columns == 0 { 70 } else { 50 });
        } else {
            builder.x_label_area_size(4).y_label_area_size(4);
        }
        // x in hundredths of a slot: plotters takes custom tick points on an integer axis
        // (not on f64, whose formatting option rules out `with_key_points` in 0.3.7).
        let slots = order.len() as i32;
        // Without a font, no ticks: each would carry a label.
        let ticks = if text {
            (0..slots).map(|i| i * SLOT).collect()
        } else {
            Vec::new()
        };
        let x_range = (-SLOT / 2..slots * SLOT - SLOT / 2).with_key_points(ticks);
        let mut chart = builder
            .build_cartesian_2d(x_range, lo..hi)
            .map_err(plot_err)?;

        let name_of = |x: &i32| {
            usize::try_from(x / SLOT)
                .ok()
                .and_then(|i| order.get(i))
                .cloned()
                .unwrap_or_default()
        };
        let mut mesh = chart.configure_mesh();
        mesh.disable_x_mesh()
            .bold_line_style(BLACK.mix(0.15))
            .light_line_style(TRANSPARENT);
        if text {
            mesh.x_label_formatter(&name_of)
                .y_label_formatter(&|y| format!("{y:.2}"))
                .label_style((FAMILY, 14))
                .axis_desc_style((FAMILY, 15));
            if i % columns == 0 {
                mesh.y_desc("normalised makespan");
            }
        } else {
            mesh.x_labels(0).y_labels(0);
        }
        mesh.draw().map_err(plot_err)?;

        for (slot, method) in order.iter().enumerate() {
            let Some(values) = by_method.get(method.as_str()) else {
                continue;
            };
            let b = BoxStats::of(values);
            let colour = COLOURS[slot % COLOURS.len()];
            let x = slot as i32 * SLOT;
            let (half, cap) = (SLOT * 3 / 10, SLOT * 3 / 20);
            chart
                .draw_series([
                    Rectangle::new(
                        [(x - half, b.q1), (x + half, b.q3)],
                        colour.mix(0.35).filled(),
                    ),
                    Rectangle::new([(x - half, b.q1), (x + half, b.q3)], colour.stroke_width(2)),
                ])
                .map_err(plot_err)?;
            let line = |points: Vec<(i32, f64)>, style: ShapeStyle| PathElement::new(points, style);
            chart
                .draw_series([
                    line(vec![(x, b.q3), (x, b.whisker_high)], colour.stroke_width(2)),
                    line(vec![(x, b.q1), (x, b.whisker_low)], colour.stroke_width(2)),
                    line(
                        vec![(x - cap, b.whisker_high), (x + cap, b.whisker_high)],
                        colour.stroke_width(2),
                    ),
                    line(
                        vec![(x - cap, b.whisker_low), (x + cap, b.whisker_low)],
                        colour.stroke_width(2),
                    ),
                    line(
                        vec![(x - half, b.median), (x + half, b.median)],
                        BLACK.stroke_width(2),
                    ),
                ])
                .map_err(plot_err)?;
            chart
                .draw_series(
                    b.outliers
                        .iter()
                        .map(|&v| Circle::new((x, v), 2, colour.mix(0.6).filled())),
                )
                .map_err(plot_err)?;
        }
    }
    root.present().map_err(plot_err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::record::EpisodeKey;

    fn records() -> Vec<EpisodeRecord> {
        let mut v = Vec::new();
        for case in [1, 2, 3, 4, 5, 6, 8] {
            for (m, method) in ["cobos", "ra", "md", "da"].into_iter().enumerate() {
                for seed in 0..40u64 {
                    // A spread that grows with the method, and an outlier per box.
                    let spread = ((seed * 37 + case as u64 * 11) % 40) as f64 / 40.0;
                    let outlier = if seed == 0 { 0.4 } else { 0.0 };
                    let value = 1.1 + 0.03 * m as f64 + 0.15 * spread + outlier;
                    v.push(EpisodeRecord {
                        key: EpisodeKey {
                            case,
                            method: method.to_string(),
                            dist_seed: seed % 5,
                            schedule_seed: seed,
                            sim_seed: 0,
                            det_job: seed % 2 == 0,
                        },
                        planned_makespan: None,
                        final_makespan: 100.0 * value,
                        normalized_makespan: value,
                        rejections: 0,
                        replans: 0,
                        solve_ms_p50: 0.0,
                        solve_ms_max: 0.0,
                        wall_ms: 0.0,
                    });
                }
            }
        }
        v
    }

    fn methods() -> Vec<String> {
        ["cobos", "ra", "md", "da"].map(String::from).to_vec()
    }

    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).expect("the PNG was written");
        assert!(bytes.len() > 1000, "{} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("tandem-boxplot-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir is writable");
        dir
    }

    #[test]
    fn writes_a_png() {
        let dir = temp_dir("png");
        let path = dir.join("boxplot.png");
        draw_boxplot(&path, &records(), &methods()).expect("drawn");
        assert_png(&path);
        std::fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn draws_without_a_font() {
        let dir = temp_dir("no-font");
        let path = dir.join("boxplot.png");
        draw(&path, &records(), &methods(), false).expect("drawn");
        assert_png(&path);
        std::fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn no_episodes_is_an_error() {
        let dir = temp_dir("empty");
        let e = draw_boxplot(&dir.join("b.png"), &[], &methods()).expect_err("nothing to draw");
        assert!(e.to_string().ends_with("cannot draw: no episodes"), "{e}");
        std::fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn box_statistics_like_matplotlib() {
        // Sorted -9, 1..8, 30: q1 2.25, median 4.5, q3 6.75 (numpy linear); fences -4.5, 13.5.
        let b = BoxStats::of(&[8.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 30.0, -9.0]);
        assert_eq!(
            (b.q1, b.median, b.q3, b.whisker_low, b.whisker_high),
            (2.25, 4.5, 6.75, 1.0, 8.0)
        );
        assert_eq!(b.outliers, vec![-9.0, 30.0]);
        let one = BoxStats::of(&[2.0]);
        assert_eq!((one.whisker_low, one.whisker_high), (2.0, 2.0));
    }
}
