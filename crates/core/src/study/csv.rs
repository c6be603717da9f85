//! `episodes.csv`: one [`EpisodeRecord`] per line, header [`COLUMNS`].
//!
//! Hand-written rather than through a CSV library so that the bytes are fixed by this file
//! alone: fields never need quoting (a method name with `,` `"` or a line break is refused),
//! floats are Rust's shortest round-trip `{}` (timing columns: 3 decimals), `det_job` is
//! `true`/`false`, an absent `planned_makespan` is empty, and every line ends in `\n`.
//!
//! A study appends rows as episodes finish ([`append_rows`]), so a killed run leaves at worst
//! one partial last line; [`read_episodes`] drops that line with a warning and is strict about
//! everything else. [`rewrite_sorted`] then gives a file whose row order does not depend on
//! thread scheduling.

use std::collections::HashMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::record::{COLUMNS, EpisodeKey, EpisodeRecord};
use crate::limits;

/// Why a study file cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    /// A line of a study file that cannot be used: `FILE:LINE: problem`.
    #[error("{file}:{line}: {problem}")]
    Parse {
        file: String,
        line: usize,
        problem: String,
    },
    /// A record that cannot be written, e.g. a NaN makespan or a method name with a comma.
    #[error("episode {key}: {problem}")]
    BadRecord { key: String, problem: String },
    /// Two records with the same key: the file would count that episode twice, and no order
    /// of the two is deterministic.
    #[error("episode {key} appears twice")]
    DuplicateKey { key: String },
    #[error("{}: cannot draw: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}

impl StudyError {
    pub(crate) fn io(path: &Path) -> impl FnOnce(io::Error) -> StudyError + '_ {
        move |source| StudyError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// What [`read_episodes`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Episodes {
    /// In file order.
    pub records: Vec<EpisodeRecord>,
    /// `FILE:LINE: ...` for each line that was dropped (only a partial last line is).
    pub warnings: Vec<String>,
}

/// A short, unambiguous name for a key in messages.
pub fn key_label(key: &EpisodeKey) -> String {
    format!(
        "case={} method={} dist_seed={} schedule_seed={} sim_seed={} det_job={}",
        key.case, key.method, key.dist_seed, key.schedule_seed, key.sim_seed, key.det_job
    )
}

fn header_line() -> String {
    let mut line = COLUMNS.join(",");
    line.push('\n');
    line
}

/// Writes the header line (with its `\n`).
pub fn write_header<W: Write>(w: &mut W) -> io::Result<()> {
    w.write_all(header_line().as_bytes())
}

/// One record as a line of `episodes.csv`, `\n` included. Refuses what could not be read
/// back as written: a method name that is empty or would need quoting, a non-finite number.
pub fn format_row(r: &EpisodeRecord) -> Result<String, StudyError> {
    let bad = |problem: String| StudyError::BadRecord {
        key: key_label(&r.key),
        problem,
    };
    let k = &r.key;
    if k.method.is_empty() || k.method.contains([',', '"', '\n', '\r']) {
        return Err(bad(format!(
            "method name {:?} is empty or contains a comma, quote or line break",
            k.method
        )));
    }
    let floats = [
        ("planned_makespan", r.planned_makespan.unwrap_or(0.0)),
        ("final_makespan", r.final_makespan),
        ("normalized_makespan", r.normalized_makespan),
        ("solve_ms_p50", r.solve_ms_p50),
        ("solve_ms_max", r.solve_ms_max),
        ("wall_ms", r.wall_ms),
    ];
    for (column, value) in floats {
        if !value.is_finite() {
            return Err(bad(format!("{column} is {value}, not a finite number")));
        }
    }
    let planned = r.planned_makespan.map_or(String::new(), |v| v.to_string());
    Ok(format!(
        "{},{},{},{},{},{},{},{},{},{},{},{:.3},{:.3},{:.3}\n",
        k.case,
        k.method,
        k.dist_seed,
        k.schedule_seed,
        k.sim_seed,
        k.det_job,
        planned,
        r.final_makespan,
        r.normalized_makespan,
        r.rejections,
        r.replans,
        r.solve_ms_p50,
        r.solve_ms_max,
        r.wall_ms,
    ))
}

fn format_rows<'a>(
    records: impl IntoIterator<Item = &'a EpisodeRecord>,
) -> Result<String, StudyError> {
    let mut out = String::new();
    for r in records {
        out.push_str(&format_row(r)?);
    }
    Ok(out)
}

/// Appends `records` to `path`, creating it with the header if it is new or empty.
///
/// Every row is formatted before anything is written, so a bad record writes nothing. The
/// rows go out in one `write` and are in the kernel when this returns: a killed process loses
/// nothing that was appended (no fsync: a power cut may). If an earlier run was killed
/// mid-line, that partial last line is cut off first so that the new rows start on a line of
/// their own; it is the line [`read_episodes`] would drop, and its episode was never recorded.
/// An existing file with another header is an error. Meant for a single writer.
pub fn append_rows(path: &Path, records: &[EpisodeRecord]) -> Result<(), StudyError> {
    let rows = format_rows(records)?;
    let mut file = OpenOptions::new()
        .read(true)
        .append(true)
        .create(true)
        .open(path)
        .map_err(StudyError::io(path))?;
    let len = cut_partial_line(&mut file).map_err(StudyError::io(path))?;
    let mut out = String::new();
    if len == 0 {
        out.push_str(&header_line());
    } else {
        check_header(&mut file, path)?;
    }
    out.push_str(&rows);
    file.write_all(out.as_bytes())
        .map_err(StudyError::io(path))?;
    file.flush().map_err(StudyError::io(path))
}

/// Truncates `file` after its last `\n` if it does not end in one; returns the new length.
/// Reads backwards from the end so that appending stays cheap on a large file.
fn cut_partial_line(file: &mut File) -> io::Result<u64> {
    const CHUNK: u64 = 4096;
    let len = file.metadata()?.len();
    let mut end = len;
    let mut buf = vec![0u8; CHUNK as usize];
    while end > 0 {
        let start = end.saturating_sub(CHUNK);
        let chunk = &mut buf[..(end - start) as usize];
        file.seek(SeekFrom::Start(start))?;
        file.read_exact(chunk)?;
        if let Some(i) = chunk.iter().rposition(|&b| b == b'\n') {
            let keep = start + i as u64 + 1;
            if keep < len {
                file.set_len(keep)?;
            }
            return Ok(keep);
        }
        end = start;
    }
    if len > 0 {
        file.set_len(0)?;
    }
    Ok(0)
}

fn check_header(file: &mut File, path: &Path) -> Result<(), StudyError> {
    let expected = header_line();
    // One byte more than the header, to see that the first line ends where it should.
    let mut first = Vec::with_capacity(expected.len() + 1);
    file.seek(SeekFrom::Start(0))
        .map_err(StudyError::io(path))?;
    Read::by_ref(file)
        .take(expected.len() as u64 + 1)
        .read_to_end(&mut first)
        .map_err(StudyError::io(path))?;
    if !first.starts_with(expected.as_bytes()) {
        let shown = String::from_utf8_lossy(&first);
        let shown = shown.split('\n').next().unwrap_or_default();
        return Err(StudyError::Parse {
            file: path.display().to_string(),
            line: 1,
            problem: format!("header is {shown:?}, expected {:?}", COLUMNS.join(",")),
        });
    }
    Ok(())
}

/// Writes a complete `episodes.csv` with `records` sorted by [`EpisodeKey`], so that two
/// runs of the same grid give the same bytes whatever order their threads finished in (up to
/// the [`TIMING_COLUMNS`](super::record::TIMING_COLUMNS), which measure the machine). Goes through a temporary file and a
/// rename, so the old file survives a crash mid-write. Duplicate keys are an error.
pub fn rewrite_sorted(path: &Path, records: &[EpisodeRecord]) -> Result<(), StudyError> {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by(|a, b| a.key.cmp(&b.key));
    if let Some(w) = sorted.windows(2).find(|w| w[0].key == w[1].key) {
        return Err(StudyError::DuplicateKey {
            key: key_label(&w[0].key),
        });
    }
    let mut text = header_line();
    text.push_str(&format_rows(sorted)?);
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    fs::write(&tmp, text).map_err(StudyError::io(&tmp))?;
    fs::rename(&tmp, path).map_err(StudyError::io(path))
}

/// Reads `episodes.csv`; see [`parse_episodes`].
pub fn read_episodes(path: &Path) -> Result<Episodes, StudyError> {
    let bytes = fs::read(path).map_err(StudyError::io(path))?;
    let origin = path.display().to_string();
    let text = String::from_utf8(bytes).map_err(|e| {
        let line = e.as_bytes()[..e.utf8_error().valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        StudyError::Parse {
            file: origin.clone(),
            line,
            problem: "not UTF-8".to_string(),
        }
    })?;
    parse_episodes(&text, &origin)
}

/// Parses the text of an `episodes.csv`; `origin` names it in messages.
///
/// A last line without its `\n` is what a killed writer leaves: it is dropped, with a
/// warning, even if it happens to parse (it may be a cut-off number). An empty text has no
/// records. Anything else wrong is an error `ORIGIN:LINE: problem`: a header other than
/// [`COLUMNS`], a line with another number of fields, a value that does not parse (numbers
/// must be finite), a key seen before.
pub fn parse_episodes(text: &str, origin: &str) -> Result<Episodes, StudyError> {
    let mut warnings = Vec::new();
    let mut lines: Vec<&str> = text.split('\n').collect();
    // `split` leaves "" after a final `\n`; anything else there is a partial line.
    let last = lines.pop().expect("split yields at least one piece");
    if !last.is_empty() {
        warnings.push(format!(
            "{origin}:{}: incomplete last line (no line end) dropped; was the run interrupted?",
            lines.len() + 1
        ));
    }
    let Some((header, rows)) = lines.split_first() else {
        return Ok(Episodes {
            records: Vec::new(),
            warnings,
        });
    };
    let err = |line: usize, problem: String| StudyError::Parse {
        file: origin.to_string(),
        line,
        problem,
    };
    if *header != COLUMNS.join(",") {
        return Err(err(
            1,
            format!("header is {header:?}, expected {:?}", COLUMNS.join(",")),
        ));
    }
    let mut records = Vec::with_capacity(rows.len());
    let mut seen: HashMap<EpisodeKey, usize> = HashMap::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        let line = i + 2;
        let record = parse_row(row).map_err(|problem| err(line, problem))?;
        if let Some(first) = seen.insert(record.key.clone(), line) {
            return Err(err(
                line,
                format!(
                    "episode {} appears again (first at line {first})",
                    key_label(&record.key)
                ),
            ));
        }
        records.push(record);
    }
    Ok(Episodes { records, warnings })
}

fn parse_row(row: &str) -> Result<EpisodeRecord, String> {
    let fields: Vec<&str> = row.split(',').collect();
    if fields.len() != COLUMNS.len() {
        return Err(format!(
            "expected {} fields, found {}",
            COLUMNS.len(),
            fields.len()
        ));
    }
    // Column i is COLUMNS[i]; messages name it.
    let field = |i: usize| (COLUMNS[i], fields[i]);
    let method = fields[1];
    if method.is_empty() || method.contains('"') {
        return Err(format!("column method: {method:?} is not a method name"));
    }
    let det_job = match fields[5] {
        "true" => true,
        "false" => false,
        other => return Err(format!("column det_job: {other:?} is not true or false")),
    };
    let planned_makespan = match fields[6] {
        "" => None,
        _ => Some(in_range(field(6), &limits::MAKESPAN_S)?),
    };
    let case: u8 = int(field(0))?;
    if !(1..=8).contains(&case) {
        return Err(format!("column case: {case} is not a case (1-8)"));
    }
    Ok(EpisodeRecord {
        key: EpisodeKey {
            case,
            method: method.to_string(),
            dist_seed: int(field(2))?,
            schedule_seed: int(field(3))?,
            sim_seed: int(field(4))?,
            det_job,
        },
        planned_makespan,
        final_makespan: in_range(field(7), &limits::MAKESPAN_S)?,
        normalized_makespan: in_range(field(8), &limits::NORMALIZED)?,
        rejections: int(field(9))?,
        replans: int(field(10))?,
        solve_ms_p50: in_range(field(11), &limits::MEASURED_MS)?,
        solve_ms_max: in_range(field(12), &limits::MEASURED_MS)?,
        wall_ms: in_range(field(13), &limits::MEASURED_MS)?,
    })
}

fn int<T: std::str::FromStr>((column, s): (&str, &str)) -> Result<T, String> {
    // `FromStr` for integers takes a leading `+`; the writer never does.
    if s.starts_with('+') {
        return Err(format!("column {column}: {s:?} is not an unsigned integer"));
    }
    s.parse()
        .map_err(|_| format!("column {column}: {s:?} is not an unsigned integer in range"))
}

/// A number of `column` within `range` (a makespan of 1e300 s would only break the plot).
fn in_range(field: (&str, &str), range: &limits::Range) -> Result<f64, String> {
    let v = float(field)?;
    range
        .check(&format!("column {}:", field.0), v)
        .map_err(|e| e.to_string())
}

fn float((column, s): (&str, &str)) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("column {column}: {s:?} is not a finite number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::record::TIMING_COLUMNS;

    fn record(case: u8, method: &str, seed: u64, det_job: bool) -> EpisodeRecord {
        EpisodeRecord {
            key: EpisodeKey {
                case,
                method: method.to_string(),
                dist_seed: seed % 10,
                schedule_seed: seed,
                sim_seed: 0,
                det_job,
            },
            planned_makespan: (method != "ra").then_some(100.0 + seed as f64),
            final_makespan: 123.0 + seed as f64,
            normalized_makespan: (123.0 + seed as f64) / 97.0,
            rejections: (seed % 3) as u32,
            replans: (seed % 5) as u32,
            solve_ms_p50: 12.345,
            solve_ms_max: 351.5,
            wall_ms: 3160.125,
        }
    }

    fn sample() -> Vec<EpisodeRecord> {
        let mut v = Vec::new();
        for case in [1, 4, 8] {
            for method in ["cobos", "ra", "md"] {
                for seed in 0..4 {
                    for det_job in [true, false] {
                        v.push(record(case, method, seed, det_job));
                    }
                }
            }
        }
        v
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tandem-csv-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("temp dir is writable");
        dir
    }

    fn parse_err(text: &str) -> String {
        parse_episodes(text, "e.csv")
            .expect_err("the text is invalid")
            .to_string()
    }

    #[test]
    fn header_is_columns() {
        let mut out = Vec::new();
        write_header(&mut out).expect("writing to a Vec");
        assert_eq!(
            String::from_utf8(out).expect("ascii"),
            "case,method,dist_seed,schedule_seed,sim_seed,det_job,planned_makespan,\
             final_makespan,normalized_makespan,rejections,replans,solve_ms_p50,solve_ms_max,\
             wall_ms\n"
        );
    }

    #[test]
    fn row_format_is_fixed() {
        let mut r = record(4, "ra", 7, false);
        assert_eq!(
            format_row(&r).expect("valid"),
            "4,ra,7,7,0,false,,130,1.3402061855670102,1,2,12.345,351.500,3160.125\n"
        );
        r.key.method = "cobos".into();
        r.planned_makespan = Some(0.1 + 0.2);
        r.wall_ms = 2.0 / 3.0;
        assert_eq!(
            format_row(&r).expect("valid"),
            "4,cobos,7,7,0,false,0.30000000000000004,130,1.3402061855670102,1,2,12.345,\
             351.500,0.667\n"
        );
    }

    #[test]
    fn append_then_read_round_trips() {
        let dir = temp_dir("round-trip");
        let path = dir.join("episodes.csv");
        let records = sample();
        // In pieces, as a study appends while episodes finish.
        for chunk in records.chunks(5) {
            append_rows(&path, chunk).expect("append");
        }
        let read = read_episodes(&path).expect("read");
        assert!(read.warnings.is_empty(), "{:?}", read.warnings);
        assert_eq!(read.records, records);
        let text = fs::read_to_string(&path).expect("read back");
        assert_eq!(text.matches("case,method").count(), 1, "one header");
        fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn truncated_last_line_is_dropped_with_a_warning() {
        let mut text = header_line();
        text.push_str(&format_row(&record(1, "cobos", 0, true)).expect("valid"));
        let full_second = format_row(&record(1, "cobos", 1, true)).expect("valid");
        // Even a cut that leaves a parseable line (a shortened wall_ms) is dropped.
        for cut in [1, 10, full_second.len() - 3, full_second.len() - 1] {
            let partial = format!("{text}{}", &full_second[..cut]);
            let read = parse_episodes(&partial, "e.csv").expect("tolerated");
            assert_eq!(read.records, vec![record(1, "cobos", 0, true)]);
            assert_eq!(read.warnings.len(), 1);
            assert!(read.warnings[0].starts_with("e.csv:3: incomplete last line"));
        }
        // A partial header: nothing recorded yet.
        let read = parse_episodes("case,meth", "e.csv").expect("tolerated");
        assert!(read.records.is_empty());
        assert_eq!(read.warnings.len(), 1);
        let read = parse_episodes("", "e.csv").expect("empty is fine");
        assert!(read.records.is_empty() && read.warnings.is_empty());
    }

    #[test]
    fn append_after_a_killed_run_starts_a_fresh_line() {
        let dir = temp_dir("resume");
        let path = dir.join("episodes.csv");
        append_rows(&path, &[record(1, "cobos", 0, true)]).expect("append");
        let mut f = OpenOptions::new().append(true).open(&path).expect("exists");
        f.write_all(b"1,cobos,1,1,0,tr").expect("write");
        drop(f);
        assert_eq!(read_episodes(&path).expect("read").warnings.len(), 1);
        append_rows(&path, &[record(1, "cobos", 1, true)]).expect("append");
        let read = read_episodes(&path).expect("read");
        assert!(read.warnings.is_empty());
        assert_eq!(
            read.records,
            vec![record(1, "cobos", 0, true), record(1, "cobos", 1, true)]
        );
        // Only a partial header was left: the header is written again.
        fs::write(&path, "case,met").expect("write");
        append_rows(&path, &[record(2, "md", 0, true)]).expect("append");
        assert_eq!(
            read_episodes(&path).expect("read").records,
            vec![record(2, "md", 0, true)]
        );
        fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn append_refuses_another_header() {
        let dir = temp_dir("other-header");
        let path = dir.join("episodes.csv");
        fs::write(&path, "case,method\n1,cobos\n").expect("write");
        let e = append_rows(&path, &[record(1, "cobos", 0, true)]).expect_err("other header");
        assert!(
            e.to_string()
                .starts_with(&format!("{}:1: header is \"case,method\"", path.display())),
            "{e}"
        );
        assert_eq!(
            fs::read_to_string(&path).expect("read"),
            "case,method\n1,cobos\n",
            "nothing written"
        );
        fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn errors_name_the_line() {
        let header = header_line();
        let good = format_row(&record(1, "cobos", 0, true)).expect("valid");
        let e = parse_err(&format!("case,method,dist_seed\n{good}"));
        assert!(
            e.starts_with("e.csv:1: header is \"case,method,dist_seed\""),
            "{e}"
        );

        let bad_number = good.replace(",123,", ",13x,");
        let e = parse_err(&format!("{header}{good}{bad_number}"));
        assert_eq!(
            e,
            "e.csv:3: column final_makespan: \"13x\" is not a finite number"
        );

        let e = parse_err(&format!("{header}{}", good.replace("1,cobos", "-1,cobos")));
        assert_eq!(
            e,
            "e.csv:2: column case: \"-1\" is not an unsigned integer in range"
        );
        let e = parse_err(&format!("{header}{}", good.replace("1,cobos", "300,cobos")));
        assert!(e.starts_with("e.csv:2: column case: \"300\""), "{e}");

        let e = parse_err(&format!("{header}{}", good.replace(",123,", ",NaN,")));
        assert_eq!(
            e,
            "e.csv:2: column final_makespan: \"NaN\" is not a finite number"
        );

        let e = parse_err(&format!("{header}{}", good.replace(",true,", ",yes,")));
        assert_eq!(e, "e.csv:2: column det_job: \"yes\" is not true or false");

        // Numbers out of their range (crate::limits) are errors too.
        let e = parse_err(&format!("{header}{}", good.replace(",123,", ",1e300,")));
        assert_eq!(
            e,
            "e.csv:2: column final_makespan: 1e300 is out of range [0, 1e7] s"
        );
        let e = parse_err(&format!("{header}{}", good.replace("1,cobos", "9,cobos")));
        assert_eq!(e, "e.csv:2: column case: 9 is not a case (1-8)");

        let e = parse_err(&format!("{header}{good}{}", good.replacen(",", ",,", 1)));
        assert_eq!(e, "e.csv:3: expected 14 fields, found 15");
        let e = parse_err(&format!("{header}\n{good}"));
        assert_eq!(e, "e.csv:2: expected 14 fields, found 1");

        let e = parse_err(&format!("{header}{good}{good}"));
        assert!(e.starts_with("e.csv:3: episode case=1 method=cobos"), "{e}");
        assert!(e.ends_with("appears again (first at line 2)"), "{e}");
    }

    #[test]
    fn unwritable_records_are_refused() {
        let mut r = record(1, "co,bos", 0, true);
        assert!(format_row(&r).is_err());
        r.key.method = "cobos".into();
        r.normalized_makespan = f64::NAN;
        let e = format_row(&r).expect_err("NaN");
        assert!(e.to_string().contains("normalized_makespan is NaN"), "{e}");
        r.normalized_makespan = 1.0;
        r.planned_makespan = Some(f64::INFINITY);
        assert!(format_row(&r).is_err());
    }

    #[test]
    fn rewrite_sorted_is_independent_of_order() {
        let dir = temp_dir("sorted");
        let records = sample();
        let mut a = records.clone();
        a.reverse();
        let mut b = records.clone();
        // A fixed interleaving, as threads might finish.
        b.sort_by_key(|r| (r.key.schedule_seed * 7 + r.key.case as u64) % 5);
        assert_ne!(a, b);
        rewrite_sorted(&dir.join("a.csv"), &a).expect("write");
        rewrite_sorted(&dir.join("b.csv"), &b).expect("write");
        let bytes_a = fs::read(dir.join("a.csv")).expect("read");
        assert_eq!(bytes_a, fs::read(dir.join("b.csv")).expect("read"));
        let read = read_episodes(&dir.join("a.csv")).expect("read");
        let mut sorted = records.clone();
        sorted.sort_by(|x, y| x.key.cmp(&y.key));
        assert_eq!(read.records, sorted);
        assert!(!dir.join("a.csv.tmp").exists());

        let mut dup = records.clone();
        dup.push(records[3].clone());
        assert!(matches!(
            rewrite_sorted(&dir.join("c.csv"), &dup),
            Err(StudyError::DuplicateKey { .. })
        ));
        fs::remove_dir_all(dir).expect("clean up");
    }

    #[test]
    fn timing_columns_have_three_decimals() {
        let r = record(1, "cobos", 0, true);
        let row = format_row(&r).expect("valid");
        let fields: Vec<&str> = row.trim_end().split(',').collect();
        for column in TIMING_COLUMNS {
            let i = COLUMNS.iter().position(|c| *c == column).expect("a column");
            let decimals = fields[i].split('.').nth(1).expect("a decimal point");
            assert_eq!(decimals.len(), 3, "{column} = {}", fields[i]);
        }
    }
}
