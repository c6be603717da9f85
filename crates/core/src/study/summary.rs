//! The paper's table: per case and method, the mean, p10, p90 and std of the normalised
//! makespan, and the mean's ratio to a reference method's.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use super::csv::StudyError;
use super::record::EpisodeRecord;

/// One case × method of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    pub case: u8,
    pub method: String,
    /// Episodes pooled: all seeds and both `det_job` values.
    pub n: usize,
    pub mean: f64,
    /// 10th and 90th percentiles, linear interpolation between order statistics (numpy's
    /// default, `method="linear"`).
    pub p10: f64,
    pub p90: f64,
    /// Population standard deviation (ddof = 0), as the paper's table (`np.std`).
    pub std: f64,
    /// `mean` over the reference method's mean in the same case; `None` when that case has no
    /// episode of the reference method.
    pub ratio_to_reference: Option<f64>,
}

/// The order in which methods are shown: those of `listed` by first appearance, then any
/// other of `found` alphabetically. Listed methods that are not found are kept, so a plot's
/// boxes stay in the same places in every case.
pub fn method_order<'a>(
    listed: &[String],
    found: impl IntoIterator<Item = &'a str>,
) -> Vec<String> {
    let mut order: Vec<String> = Vec::new();
    for m in listed {
        if !order.contains(m) {
            order.push(m.clone());
        }
    }
    let mut others: Vec<&str> = found
        .into_iter()
        .filter(|m| !listed.iter().any(|l| l == m))
        .collect();
    others.sort_unstable();
    others.dedup();
    order.extend(others.into_iter().map(String::from));
    order
}

/// Summarises `normalized_makespan` per (case, method), sorted by case and then by
/// [`method_order`] of `methods`. The result does not depend on the order of `records`: each
/// group's values are sorted before they are summed.
pub fn summarize(
    records: &[EpisodeRecord],
    reference_method: &str,
    methods: &[String],
) -> Vec<SummaryRow> {
    let mut groups: BTreeMap<(u8, &str), Vec<f64>> = BTreeMap::new();
    for r in records {
        groups
            .entry((r.key.case, r.key.method.as_str()))
            .or_default()
            .push(r.normalized_makespan);
    }
    let order = method_order(methods, groups.keys().map(|(_, m)| *m));
    let rank = |m: &str| {
        order
            .iter()
            .position(|o| o == m)
            .expect("method_order includes every method found")
    };
    let mut rows: Vec<SummaryRow> = groups
        .into_iter()
        .map(|((case, method), mut values)| {
            values.sort_by(f64::total_cmp);
            let stats = Stats::of_sorted(&values);
            SummaryRow {
                case,
                method: method.to_string(),
                n: values.len(),
                mean: stats.mean,
                p10: stats.p10,
                p90: stats.p90,
                std: stats.std,
                ratio_to_reference: None,
            }
        })
        .collect();
    rows.sort_by_key(|r| (r.case, rank(&r.method)));
    let reference: BTreeMap<u8, f64> = rows
        .iter()
        .filter(|r| r.method == reference_method)
        .map(|r| (r.case, r.mean))
        .collect();
    for r in &mut rows {
        r.ratio_to_reference = reference.get(&r.case).map(|m| r.mean / m);
    }
    rows
}

struct Stats {
    mean: f64,
    p10: f64,
    p90: f64,
    std: f64,
}

impl Stats {
    /// `sorted` is non-empty and ascending.
    fn of_sorted(sorted: &[f64]) -> Stats {
        let n = sorted.len() as f64;
        let mean = sorted.iter().sum::<f64>() / n;
        let squares: f64 = sorted.iter().map(|x| (x - mean) * (x - mean)).sum();
        Stats {
            mean,
            p10: quantile_sorted(sorted, 0.1),
            p90: quantile_sorted(sorted, 0.9),
            std: (squares / n).sqrt(),
        }
    }
}

pub use crate::stats::quantile_sorted;

/// Writes the rows as CSV, header `case,method,n,mean,p10,p90,std,ratio_to_reference`.
/// Numbers are shortest round-trip; an undefined std (n = 1) or a missing ratio is empty.
pub fn write_summary_csv(path: &Path, rows: &[SummaryRow]) -> Result<(), StudyError> {
    let mut text = String::from("case,method,n,mean,p10,p90,std,ratio_to_reference\n");
    let opt = |v: Option<f64>| {
        v.filter(|v| v.is_finite())
            .map_or(String::new(), |v| v.to_string())
    };
    for r in rows {
        writeln!(
            text,
            "{},{},{},{},{},{},{},{}",
            r.case,
            r.method,
            r.n,
            r.mean,
            r.p10,
            r.p90,
            opt(Some(r.std)),
            opt(r.ratio_to_reference)
        )
        .expect("writing to a String");
    }
    std::fs::write(path, text).map_err(StudyError::io(path))
}

/// An aligned plain-text table, one line per case × method; numbers to 4 decimals, `-` for
/// an undefined std or a missing ratio.
pub fn format_table(rows: &[SummaryRow]) -> String {
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:.4}")
        } else {
            "-".to_string()
        }
    };
    let header = ["case", "method", "n", "mean", "p10", "p90", "std", "ratio"].map(String::from);
    let mut cells: Vec<[String; 8]> = vec![header];
    for r in rows {
        cells.push([
            r.case.to_string(),
            r.method.clone(),
            r.n.to_string(),
            num(r.mean),
            num(r.p10),
            num(r.p90),
            num(r.std),
            r.ratio_to_reference.map_or("-".to_string(), num),
        ]);
    }
    let mut widths = [0usize; 8];
    for row in &cells {
        for (w, c) in widths.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    for row in &cells {
        let mut line = String::new();
        for (i, (c, w)) in row.iter().zip(widths).enumerate() {
            if i > 0 {
                line.push_str("  ");
            }
            // The method name reads left to right; numbers line up on the right.
            if i == 1 {
                write!(line, "{c:<w$}")
            } else {
                write!(line, "{c:>w$}")
            }
            .expect("writing to a String");
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::record::EpisodeKey;

    fn record(case: u8, method: &str, seed: u64, det_job: bool, value: f64) -> EpisodeRecord {
        EpisodeRecord {
            key: EpisodeKey {
                case,
                method: method.to_string(),
                dist_seed: 0,
                schedule_seed: seed,
                sim_seed: 0,
                det_job,
            },
            planned_makespan: None,
            final_makespan: value * 100.0,
            normalized_makespan: value,
            rejections: 0,
            replans: 0,
            solve_ms_p50: 0.0,
            solve_ms_max: 0.0,
            wall_ms: 0.0,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    /// Case 3: cobos 1..=10 (half with det_job); md twice that; zz a single episode.
    /// Case 1: only md, so no reference.
    fn hand_built() -> Vec<EpisodeRecord> {
        let mut v = Vec::new();
        for i in 1..=10u64 {
            v.push(record(3, "md", i, i % 2 == 0, 2.0 * i as f64));
            v.push(record(3, "cobos", i, i % 2 == 0, i as f64));
        }
        v.push(record(3, "zz", 0, true, 1.5));
        v.push(record(1, "md", 0, true, 1.25));
        v.push(record(1, "md", 1, false, 1.75));
        v.reverse();
        v
    }

    #[test]
    fn known_statistics() {
        let methods = ["cobos".to_string(), "md".to_string()];
        let rows = summarize(&hand_built(), "cobos", &methods);
        let order: Vec<(u8, &str)> = rows.iter().map(|r| (r.case, r.method.as_str())).collect();
        assert_eq!(order, [(1, "md"), (3, "cobos"), (3, "md"), (3, "zz")]);

        // numpy: mean 5.5, quantile(.1) 1.9, quantile(.9) 9.1, std 2.8722813232690143.
        let cobos = &rows[1];
        assert_eq!(cobos.n, 10);
        assert!(close(cobos.mean, 5.5));
        assert!(close(cobos.p10, 1.9), "{}", cobos.p10);
        assert!(close(cobos.p90, 9.1), "{}", cobos.p90);
        assert!(close(cobos.std, 2.8722813232690143), "{}", cobos.std);
        assert_eq!(cobos.ratio_to_reference, Some(1.0));

        let md = &rows[2];
        assert!(close(md.mean, 11.0) && close(md.p10, 3.8) && close(md.p90, 18.2));
        assert!(close(md.std, 2.0 * 2.8722813232690143));
        assert!(close(md.ratio_to_reference.expect("cobos in case 3"), 2.0));

        let zz = &rows[3];
        assert_eq!((zz.n, zz.mean, zz.p10, zz.p90), (1, 1.5, 1.5, 1.5));
        assert_eq!(zz.std, 0.0);

        let case1 = &rows[0];
        assert_eq!(case1.n, 2);
        assert!(close(case1.mean, 1.5) && close(case1.p10, 1.3) && close(case1.p90, 1.7));
        assert!(close(case1.std, 0.25));
        assert_eq!(case1.ratio_to_reference, None);
    }

    #[test]
    fn result_does_not_depend_on_record_order() {
        let a = hand_built();
        let mut b = a.clone();
        b.sort_by(|x, y| x.key.cmp(&y.key));
        let methods = ["md".to_string()];
        // Debug text: compares every field, floats bit for bit as printed.
        let show = |r: &[EpisodeRecord]| format!("{:?}", summarize(r, "md", &methods));
        assert_eq!(show(&a), show(&b));
    }

    #[test]
    fn quantiles_match_numpy() {
        // numpy.quantile([1, 2, 4, 8], [0, .1, .25, .5, .9, 1])
        let s = [1.0, 2.0, 4.0, 8.0];
        let expected = [1.0, 1.3, 1.75, 3.0, 6.8, 8.0];
        for (q, e) in [0.0, 0.1, 0.25, 0.5, 0.9, 1.0].into_iter().zip(expected) {
            assert!(close(quantile_sorted(&s, q), e), "q={q}");
        }
        assert_eq!(quantile_sorted(&[7.0], 0.9), 7.0);
    }

    #[test]
    fn method_order_listed_first_then_alphabetical() {
        let listed = ["cobos".to_string(), "ra".to_string(), "cobos".to_string()];
        let order = method_order(&listed, ["md", "da", "cobos", "md"]);
        assert_eq!(order, ["cobos", "ra", "da", "md"]);
    }

    #[test]
    fn table_and_csv() {
        let methods = ["cobos".to_string(), "md".to_string()];
        let rows = summarize(&hand_built(), "cobos", &methods);
        let table = format_table(&rows);
        let expected = "\
case  method   n     mean     p10      p90     std   ratio
   1  md       2   1.5000  1.3000   1.7000  0.2500       -
   3  cobos   10   5.5000  1.9000   9.1000  2.8723  1.0000
   3  md      10  11.0000  3.8000  18.2000  5.7446  2.0000
   3  zz       1   1.5000  1.5000   1.5000  0.0000  0.2727
";
        assert_eq!(table, expected);

        let dir = std::env::temp_dir().join(format!("tandem-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir is writable");
        let path = dir.join("summary.csv");
        write_summary_csv(&path, &rows).expect("write");
        let text = std::fs::read_to_string(&path).expect("read");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "case,method,n,mean,p10,p90,std,ratio_to_reference"
        );
        assert_eq!(lines[1], "1,md,2,1.5,1.3,1.7,0.25,");
        assert_eq!(lines[2], "3,cobos,10,5.5,1.9,9.1,2.8722813232690143,1");
        assert!(
            lines[4].starts_with("3,zz,1,1.5,1.5,1.5,0,0.2727"),
            "{}",
            lines[4]
        );
        std::fs::remove_dir_all(dir).expect("clean up");
    }
}
