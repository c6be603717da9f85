//! Compact terminal Gantt charts: one row per lane (agent), phases drawn as glyphs.

use std::fmt::Write;

/// One task on one lane: its phase boundaries `[start, execution, completion, end]`.
#[derive(Clone, Debug)]
pub struct Bar {
    pub lane: usize,
    pub bounds: [i64; 4],
    pub label: String,
}

/// Glyphs for preparation, execution and completion.
const GLYPHS: [char; 3] = ['░', '█', '▒'];

/// Draws `bars` on `lanes` in about `width` columns. Each lane gets a row of phase glyphs and a
/// row of labels at the tasks' starts (where they fit); an axis in ticks closes the chart.
pub fn render(lanes: &[String], bars: &[Bar], width: usize) -> String {
    let end = bars.iter().map(|b| b.bounds[3]).max().unwrap_or(0).max(1);
    let start = bars
        .iter()
        .map(|b| b.bounds[0])
        .min()
        .unwrap_or(0)
        .min(end - 1);
    let span = (end - start) as f64;
    let width = width.max(10);
    let col = |t: i64| (((t - start) as f64 / span) * width as f64).round() as usize;
    let name_width = lanes.iter().map(|l| l.chars().count()).max().unwrap_or(0);
    let mut out = String::new();
    for (lane, name) in lanes.iter().enumerate() {
        let mut glyphs = vec![' '; width + 1];
        let mut labels = vec![' '; width + 16];
        let mut on_lane: Vec<&Bar> = bars.iter().filter(|b| b.lane == lane).collect();
        on_lane.sort_by_key(|b| b.bounds[0]);
        for bar in &on_lane {
            for k in 0..3 {
                let (a, b) = (col(bar.bounds[k]), col(bar.bounds[k + 1]));
                // A phase of positive length shows at least one glyph.
                let b = if bar.bounds[k + 1] > bar.bounds[k] {
                    b.max(a + 1)
                } else {
                    b
                };
                for g in glyphs.iter_mut().take(b.min(width + 1)).skip(a) {
                    *g = GLYPHS[k];
                }
            }
            let at = col(bar.bounds[0]);
            let free = labels[at..(at + bar.label.len() + 1).min(labels.len())]
                .iter()
                .all(|c| *c == ' ');
            if free {
                for (i, ch) in bar.label.chars().enumerate() {
                    if let Some(slot) = labels.get_mut(at + i) {
                        *slot = ch;
                    }
                }
            }
        }
        let _ = writeln!(
            out,
            "{name:>name_width$} │{}",
            glyphs.iter().collect::<String>().trim_end()
        );
        let _ = writeln!(
            out,
            "{:>name_width$} │{}",
            "",
            labels.iter().collect::<String>().trim_end()
        );
    }
    // Axis with about five labelled ticks.
    let step = nice_step((end - start) as f64 / 5.0);
    let mut axis = vec!['─'; width + 1];
    let mut marks = vec![' '; width + 12];
    let mut t = (start as f64 / step).ceil() * step;
    while t <= end as f64 {
        let c = col(t as i64);
        if c <= width {
            axis[c] = '┴';
            for (i, ch) in format!("{}", t as i64).chars().enumerate() {
                if let Some(slot) = marks.get_mut(c + i) {
                    *slot = ch;
                }
            }
        }
        t += step;
    }
    let _ = writeln!(
        out,
        "{:>name_width$} └{}",
        "",
        axis.iter().collect::<String>()
    );
    let _ = writeln!(
        out,
        "{:>name_width$}  {}",
        "",
        marks.iter().collect::<String>().trim_end()
    );
    let _ = writeln!(
        out,
        "{:>name_width$}  {} preparation  {} execution  {} completion",
        "", GLYPHS[0], GLYPHS[1], GLYPHS[2]
    );
    out
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let raw = raw.max(1.0);
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * power)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * power)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_each_lane_with_its_phases_and_labels() {
        let lanes = vec!["robot".to_string(), "human".to_string()];
        let bars = vec![
            Bar {
                lane: 0,
                bounds: [0, 4, 7, 9],
                label: "t00".into(),
            },
            Bar {
                lane: 1,
                bounds: [0, 7, 10, 12],
                label: "t01".into(),
            },
        ];
        let chart = render(&lanes, &bars, 24);
        // 24 columns for 12 ticks: two columns a tick. The robot prepares [0, 4), executes
        // [4, 7) and completes [7, 9); the human executes [7, 10) after it, then completes.
        // The axis is labelled every 5 ticks (about five labels), at columns 0, 10 and 20.
        let expected = [
            "robot │░░░░░░░░██████▒▒▒▒",
            "      │t00",
            "human │░░░░░░░░░░░░░░██████▒▒▒▒",
            "      │t01",
            "      └┴─────────┴─────────┴────",
            "       0         5         10",
            "       ░ preparation  █ execution  ▒ completion",
        ];
        assert_eq!(chart.lines().collect::<Vec<_>>(), expected, "\n{chart}");
        // Execution glyphs never share a column between the two lanes (the area is shared).
        let exec_cols = |l: &str| -> Vec<usize> {
            l.chars()
                .enumerate()
                .filter(|(_, c)| *c == '█')
                .map(|(i, _)| i)
                .collect()
        };
        let lines: Vec<&str> = chart.lines().collect();
        let (r, h) = (exec_cols(lines[0]), exec_cols(lines[2]));
        assert!(r.iter().all(|c| !h.contains(c)), "{chart}");
    }

    #[test]
    fn a_zero_length_phase_draws_nothing_and_a_short_one_at_least_a_column() {
        let lanes = vec!["a".to_string()];
        // 100 ticks on 10 columns: the 1-tick execution still shows, the empty completion not.
        let bars = vec![Bar {
            lane: 0,
            bounds: [0, 99, 100, 100],
            label: "x".into(),
        }];
        let chart = render(&lanes, &bars, 10);
        let row = chart.lines().next().expect("a row");
        assert_eq!(row, "a │░░░░░░░░░░█", "\n{chart}");
    }
}
