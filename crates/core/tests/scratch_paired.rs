// Scratch (not committed): paired runs against the authors' numbers.
use std::collections::BTreeMap;
use tandem_core::sim::{self, Response, Scenario, Seeds, WorldConfig, methods};

#[test]
fn paired() {
    let dir = std::env::var("PAIRED").unwrap_or("/work/cobos-data/paired".into());
    let meths: Vec<String> = std::env::var("METHODS")
        .unwrap_or("md,da,cobos-paper,cobos".into())
        .split(',')
        .map(String::from)
        .collect();
    let cases: Vec<u32> = std::env::var("CASES")
        .unwrap_or("1,2,3,4,5,6,7,8".into())
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    let text = std::fs::read_to_string(format!("{dir}/authors.csv")).unwrap();
    // (case,d,k,s,det,method) -> makespan
    let mut theirs: BTreeMap<(u32, u64, u64, u64, bool, String), f64> = BTreeMap::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        theirs.insert(
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
                f[3].parse().unwrap(),
                f[4] == "true",
                f[5].to_string(),
            ),
            f[6].parse().unwrap(),
        );
    }
    let keys: Vec<_> = theirs.keys().filter(|k| k.5 == "md").cloned().collect();
    let map_m = |m: &str| {
        match m {
            "md" => "md",
            "da" => "da",
            _ => "cobos",
        }
        .to_string()
    };
    for &case in &cases {
        let mut line = format!("case {case}:");
        for m in &meths {
            let (mut ours, mut their, mut exact, mut n) = (0.0, 0.0, 0, 0);
            for k in keys.iter().filter(|k| k.0 == case) {
                let set = tandem_core::task::load(std::path::Path::new(&format!(
                    "{dir}/case{}-d{}.toml",
                    k.0, k.1
                )))
                .unwrap();
                let tt = std::fs::read_to_string(format!(
                    "{dir}/case{}-d{}-sim{}-sched{}.json",
                    k.0, k.1, k.3, k.2
                ))
                .unwrap();
                let truth = sim::truth::parse(&tt, "t", &set).unwrap();
                let sc = Scenario::with_truth(
                    &set,
                    0,
                    Seeds::paper(k.1, k.2, k.3),
                    k.4,
                    Response::Paper,
                    &truth,
                );
                let mut world = WorldConfig::default();
                world.priority = methods::human_first(&set);
                let policy = methods::build(m, &sc, methods::Budget::default()).unwrap();
                let ep = sim::run(&sc, policy, &world).unwrap();
                let t = theirs[&(k.0, k.1, k.2, k.3, k.4, map_m(m))];
                ours += ep.makespan;
                their += t;
                n += 1;
                if ep.makespan == t {
                    exact += 1;
                }
                if std::env::var("VERBOSE").is_ok() {
                    println!("  {m} {:?} ours {} theirs {}", k, ep.makespan, t);
                }
            }
            line += &format!("  {m} {:.3} ({exact}/{n} exact)", ours / their);
        }
        println!("{line}");
    }
}

#[test]
fn grid() {
    use rayon::prelude::*;
    let meths: Vec<String> = std::env::var("METHODS")
        .unwrap_or("cobos,cobos-paper".into())
        .split(',')
        .map(String::from)
        .collect();
    let cases: Vec<u8> = std::env::var("GCASES")
        .unwrap_or("1,4,8".into())
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    let nd: u64 = std::env::var("DIST")
        .map(|v| v.parse().unwrap())
        .unwrap_or(10);
    let ns: u64 = std::env::var("SCHED")
        .map(|v| v.parse().unwrap())
        .unwrap_or(20);
    for &case in &cases {
        let mut line = format!("case {case}:");
        let mut base = 0.0;
        let t0 = std::time::Instant::now();
        for (mi, m) in meths.iter().enumerate() {
            let keys: Vec<(u64, u64, bool)> = (0..nd)
                .flat_map(|d| (0..ns).flat_map(move |s| [(d, s, false), (d, s, true)]))
                .collect();
            let total: f64 = keys
                .par_iter()
                .map(|&(d, s, det)| {
                    let set = tandem_core::task::generate::case(case, d).unwrap();
                    let tag = sim::draws::case_scenario(case, d);
                    let sc = Scenario::draw(&set, tag, Seeds::paper(d, s, 0), det, Response::Paper);
                    let mut world = WorldConfig::default();
                    world.priority = methods::human_first(&set);
                    let policy = methods::build(m, &sc, methods::Budget::default()).unwrap();
                    sim::run(&sc, policy, &world).unwrap().makespan
                })
                .sum();
            if mi == 0 {
                base = total;
            }
            line += &format!(
                "  {m} {:.1} ({:.4})",
                total / keys.len() as f64,
                total / base
            );
        }
        println!("{line}   [{:.1}s]", t0.elapsed().as_secs_f64());
    }
}
