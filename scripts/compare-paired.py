#!/usr/bin/env python3
"""Paired comparison of Tandem's methods with the CoBOS authors' own code, on their instances.

Reads an import directory written by scripts/import-cobos.py with `--run cobos,md,da`
(docs/study.md, "Paired runs with the authors' code"): the task files caseC-dD.toml, the
truth files caseC-dD-simS-schedK.json and the authors' final makespans in authors.csv. For
every episode of authors.csv (case, dist seed, schedule seed, sim seed, det_job) it runs
Tandem's methods on the same task file, truth file and det_job:

    TANDEM simulate caseC-dD.toml --truth caseC-dD-simS-schedK.json --method M
           --seed S --schedule-seed K [--det-job] --json

The truth file fixes the realised durations, the human's answers and, for the methods that
plan on one sample (cobos-paper, md, da), the planner's sample (the one the authors' planners
drew with schedule seed K). --seed and --schedule-seed only name the episode; of Tandem's
methods only `cobos` reads a seed here (its rollouts' seed comes from the schedule seed).

It writes one CSV row per (episode, Tandem method), with the authors' final makespan of the
corresponding method (their CoBOS for cobos and cobos-paper, their MD for md, their DA for
da), and prints a markdown table per case:

    python3 scripts/compare-paired.py IMPORT_DIR [--tandem target/release/tandem]
            [--csv paired.csv] [--markdown table.md] [--jobs 2]
"""

import argparse
import csv
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

METHODS = ("cobos", "cobos-paper", "md", "da")
# Which of the authors' methods each of Tandem's is paired with.
AUTHORS_METHOD = {"cobos": "cobos", "cobos-paper": "cobos", "md": "md", "da": "da"}
# The bars: cobos-paper within 3 % of their CoBOS in every case; cobos at most these
# multiples of their CoBOS.
PAPER_BAND = (0.97, 1.03)
COBOS_BAR = {1: 0.97, 4: 0.97, 8: 0.97}
COBOS_BAR_ELSEWHERE = 1.00


def read_authors(import_dir):
    """{(case, dist, sched, sim, det_job): {method: (final, not_optimal)}} from authors.csv."""
    path = os.path.join(import_dir, "authors.csv")
    try:
        f = open(path, newline="")
    except OSError as e:
        sys.exit(f"error: cannot read {path}: {e} (run scripts/import-cobos.py with --run)")
    episodes = {}
    with f:
        for row in csv.DictReader(f):
            key = (int(row["case"]), int(row["dist_seed"]), int(row["schedule_seed"]),
                   int(row["sim_seed"]), row["det_job"] == "true")
            episodes.setdefault(key, {})[row["method"]] = (
                float(row["final_makespan"]), int(row["not_optimal"]))
    return episodes


def files(import_dir, key):
    case, dist, sched, sim, _ = key
    task = os.path.join(import_dir, f"case{case}-d{dist}.toml")
    truth = os.path.join(import_dir, f"case{case}-d{dist}-sim{sim}-sched{sched}.json")
    return task, truth


def check_truth(path):
    """The sampling methods must plan on the truth file's planner sample: it must have one."""
    with open(path) as f:
        t = json.load(f)
    if not t.get("planner", {}).get("tasks"):
        sys.exit(f"error: {path} has no planner sample; cobos-paper, md and da would draw one")


def run_tandem(tandem, import_dir, key, method):
    case, dist, sched, sim, det_job = key
    task, truth = files(import_dir, key)
    cmd = [tandem, "simulate", task, "--truth", truth, "--method", method,
           "--seed", str(sim), "--schedule-seed", str(sched), "--json"]
    if det_job:
        cmd.append("--det-job")
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}: {p.stderr.strip()}")
    out = json.loads(p.stdout)
    if out["det_job"] != det_job or out["method"] != method:
        raise RuntimeError(f"{' '.join(cmd)}: the output names another episode")
    return float(out["makespan"])


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def table(rows, cases):
    """Markdown lines: the per-case table, the exactness counts and the bars."""
    by = {}
    for r in rows:
        by.setdefault(r["case"], {}).setdefault(r["key"], {})[r["method"]] = r
    lines = [
        "| case | n | their CoBOS | their MD | their DA | cobos-paper | cobos "
        "| cobos-paper / their CoBOS: ratio of means | paired mean ratio "
        "| cobos / their CoBOS: ratio of means | paired mean ratio "
        "| cobos-paper = their CoBOS | our MD = theirs | our DA = theirs |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    bars, summary = [], {}
    pooled = {"A": [], "cp": [], "c": []}
    for case in cases + ["all"]:
        eps = (list(by.get(case, {}).values()) if case != "all"
               else [e for c in cases for e in by.get(c, {}).values()])
        eps = [e for e in eps if all(m in e for m in METHODS)]
        if not eps:
            continue
        theirs = lambda m: [e[m]["authors_final"] for e in eps]  # noqa: E731
        ours = lambda m: [e[m]["tandem_final"] for e in eps]  # noqa: E731
        a, cp, c = theirs("cobos-paper"), ours("cobos-paper"), ours("cobos")
        rm_cp, rm_c = mean(cp) / mean(a), mean(c) / mean(a)
        pr_cp = mean([x / y for x, y in zip(cp, a)])
        pr_c = mean([x / y for x, y in zip(c, a)])
        eq = lambda m: sum(e[m]["tandem_final"] == e[m]["authors_final"] for e in eps)  # noqa: E731
        n = len(eps)
        lines.append(
            f"| {case} | {n} | {mean(a):.2f} | {mean(theirs('md')):.2f} | {mean(theirs('da')):.2f} "
            f"| {mean(cp):.2f} | {mean(c):.2f} | {rm_cp:.4f} | {pr_cp:.4f} | {rm_c:.4f} "
            f"| {pr_c:.4f} | {eq('cobos-paper')}/{n} ({eq('cobos-paper') / n:.0%}) "
            f"| {eq('md')}/{n} | {eq('da')}/{n} |")
        summary[case] = dict(n=n, rm_cp=rm_cp, pr_cp=pr_cp, rm_c=rm_c, pr_c=pr_c,
                             md=eq("md"), da=eq("da"))
        if case == "all":
            continue
        bar = COBOS_BAR.get(case, COBOS_BAR_ELSEWHERE)
        for name, v in (("ratio of means", (rm_cp, rm_c)), ("paired mean ratio", (pr_cp, pr_c))):
            ok_cp = PAPER_BAND[0] <= v[0] <= PAPER_BAND[1]
            ok_c = v[1] <= bar
            bars.append((case, name, v[0], ok_cp, v[1], bar, ok_c))
    lines += ["", "| case | ratio | cobos-paper / their CoBOS | in [0.97, 1.03] "
              "| cobos / their CoBOS | bar | met |", "|---:|---|---:|---|---:|---:|---|"]
    for case, name, cp, ok_cp, c, bar, ok_c in bars:
        lines.append(f"| {case} | {name} | {cp:.4f} | {'yes' if ok_cp else '**no**'} "
                     f"| {c:.4f} | ≤ {bar:.2f} | {'yes' if ok_c else '**no**'} |")
    return lines, summary


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("import_dir", help="a directory written by scripts/import-cobos.py --run")
    ap.add_argument("--tandem", default="target/release/tandem", help="the tandem binary")
    ap.add_argument("--csv", default="paired.csv", help="where to write the per-episode rows")
    ap.add_argument("--markdown", help="also write the table to this file")
    ap.add_argument("--jobs", type=int, default=2, help="tandem runs at once")
    args = ap.parse_args()

    methods = METHODS
    episodes = read_authors(args.import_dir)
    todo = []
    for key in sorted(episodes):
        have = episodes[key]
        missing = {AUTHORS_METHOD[m] for m in methods} - set(have)
        if missing:
            sys.exit(f"error: authors.csv has no {', '.join(sorted(missing))} for episode {key}")
        check_truth(files(args.import_dir, key)[1])
        todo += [(key, m) for m in methods]

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        finals = list(pool.map(
            lambda km: run_tandem(args.tandem, args.import_dir, km[0], km[1]), todo))

    rows = []
    for (key, m), final in zip(todo, finals):
        a_final, not_opt = episodes[key][AUTHORS_METHOD[m]]
        case, dist, sched, sim, det_job = key
        rows.append(dict(key=key, case=case, dist_seed=dist, schedule_seed=sched, sim_seed=sim,
                         det_job=det_job, method=m, authors_method=AUTHORS_METHOD[m],
                         authors_final=a_final, tandem_final=final,
                         authors_not_optimal=not_opt))
    fields = ["case", "dist_seed", "schedule_seed", "sim_seed", "det_job", "method",
              "authors_method", "authors_final", "tandem_final", "authors_not_optimal"]
    with open(args.csv, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(fields)
        for r in rows:
            w.writerow([str(r[k]).lower() if isinstance(r[k], bool) else
                        (f"{r[k]:g}" if isinstance(r[k], float) else r[k]) for k in fields])

    cases = sorted({r["case"] for r in rows})
    lines, _ = table(rows, cases)
    text = "\n".join(lines) + "\n"
    print(text, end="")
    not_opt = sum(v["cobos"][1] for v in episodes.values() if "cobos" in v)
    eps_not_opt = sum(1 for v in episodes.values() if "cobos" in v and v["cobos"][1])
    note = (f"\n{len(episodes)} episodes, {len(rows)} tandem runs; their CoBOS: {not_opt} solves "
            f"stopped at the 10 s limit (not_optimal), in {eps_not_opt} episodes\n")
    print(note, end="")
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text + note)


if __name__ == "__main__":
    main()
