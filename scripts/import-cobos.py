#!/usr/bin/env python3
"""Exports the CoBOS authors' cases as Tandem task files and truth files, and runs their planners.

The authors' code (M. Ionova, P. Vanc, J. K. Behrens, CoBOS, the public JKBehrens/CoBOS
repository) is not part of Tandem. Point this script at a checkout of it; it imports their
modules, so every instance, duration and answer below is drawn by their own code:

    python3 scripts/import-cobos.py CHECKOUT OUT [--cases 1-8] [--dist-seeds 0-4]
            [--sim-seeds 0] [--schedule-seeds 1-4] [--det-job both|true|false]
            [--run cobos,md,da] [--jobs 2]

It writes, for each case c and dist seed d:

- OUT/case{c}-d{d}.toml: their Job(c, d) as a Tandem task file;
- OUT/case{c}-d{d}-sim{s}-sched{k}.json, for each sim seed s and schedule seed k: a truth
  file (docs/study.md, "Paired runs") whose `tasks` are their simulation's realised durations
  and human answers for sim seed s (answer seed = sim seed, as their study does), and whose
  `planner.tasks` is the duration sample their planners draw with schedule seed k.

With --run it also runs their methods on every (case, dist seed, schedule seed, sim seed,
det_job) and appends one row per episode to OUT/authors.csv:
`case,dist_seed,schedule_seed,sim_seed,det_job,method,final_makespan,initial_makespan,not_optimal`.
Their CoBOS runs CP-SAT with one worker (their code uses eight, which makes it differ from
run to run) and their own random seed, the schedule seed; `not_optimal` counts the solves that
stopped at their 10 s limit, the only source of run-to-run differences left.

Needs numpy, ortools, networkx and pydantic<2 (the versions the authors pinned work:
numpy 1.26.4, ortools 9.9.3963). Their plotting modules are replaced by stubs, so matplotlib,
streamlit and graphviz are not needed (nor matplotlib).
"""

import argparse
import copy
import csv
import json
import logging
import math
import multiprocessing
import os
import subprocess
import sys
import types

AGENTS = ("Robot", "Human")  # Tandem's order: robot first, as tandem generate writes
TANDEM = {"Robot": "robot", "Human": "human"}
# Their study's parameters for case 7 (run_base_scheduling_exps.py).
CASE7 = dict(agent_number=2, task_number=16, condition_number=8)


def ranges(text):
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def load_authors(checkout):
    """Imports their modules from CHECKOUT/src, with the plotting package stubbed."""
    src = os.path.join(os.path.abspath(checkout), "src")
    if not os.path.isdir(os.path.join(src, "methods")):
        sys.exit(f"error: {checkout}: no src/methods, not a checkout of the CoBOS code")
    stub = types.ModuleType("visualization")
    stub.Vis = stub.Web_vis = object
    stub.initial_and_final_schedule_save_file_name = os.devnull
    stub.comparison_save_file_name = os.devnull
    stub.schedule_save_file_name = os.devnull
    sys.modules["visualization"] = stub
    # Their case generator imports pyplot for a plotting helper that the study never calls.
    try:
        import matplotlib.pyplot  # noqa: F401
    except ImportError:
        plt = types.ModuleType("matplotlib.pyplot")
        mpl = types.ModuleType("matplotlib")
        mpl.pyplot = plt
        sys.modules["matplotlib"], sys.modules["matplotlib.pyplot"] = mpl, plt
    sys.path.insert(0, src)
    logging.disable(logging.CRITICAL)


def commit_of(checkout):
    try:
        return subprocess.run(
            ["git", "-C", checkout, "rev-parse", "HEAD"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make_job(case, dist_seed):
    from control.jobs import Job
    from inputs import RandomCase

    return Job(case, seed=dist_seed, random_case_param=RandomCase(**CASE7))


def tid(i):
    return f"t{i:02d}"


def mixture(phase_param):
    """One phase as Tandem modes. Their sampler draws int(w * 1000) normal values per mode and
    picks one of the concatenation uniformly, so each mode's effective weight is its share of
    those counts; a mode with no values never occurs."""
    means, scales, weights = phase_param
    counts = [int(w * 1000) for w in weights]
    total = sum(counts)
    return [
        (float(m), float(s), n / total)
        for m, s, n in zip(means, scales, counts)
        if n > 0
    ]


def toml_number(x):
    return repr(float(x))


def task_file(job, case, dist_seed, commit):
    lines = [
        "version = 1",
        f'name = "cobos-case-{case}-d{dist_seed}"',
        f'description = "the CoBOS authors\' case {case}, dist seed {dist_seed}, exported by '
        f'scripts/import-cobos.py from their code at {commit[:12]}"',
        "",
        'agents = ["robot", "human"]',
        'resources = ["assembly_area"]',
        "",
        "[defaults]",
        'resources = { execution = ["assembly_area"] }',
    ]
    for task in job.task_sequence:
        agents = [a for a in AGENTS if a in task.agent]
        lines += ["", "[[task]]", f'id = "{tid(task.id)}"']
        lines.append("agents = [" + ", ".join(f'"{TANDEM[a]}"' for a in agents) + "]")
        if task.conditions:
            lines.append("after = [" + ", ".join(f'"{tid(c)}"' for c in task.conditions) + "]")
        # Only an allocatable ("universal") task is ever offered; their fixed tasks carry a
        # rejection probability that their code never reads.
        if task.universal:
            lines.append(f"reject = {{ human = {toml_number(task.rejection_prob)} }}")
        for agent in agents:
            lines.append(f"[task.duration.{TANDEM[agent]}]")
            for name, phase in zip(("preparation", "execution", "completion"), task.distribution):
                lines.append(f"{name} = [")
                for m, s, w in mixture(phase):
                    lines.append(
                        f"  {{ mean = {toml_number(m)}, std = {toml_number(s)}, weight = {toml_number(w)} }},"
                    )
                lines.append("]")
    return "\n".join(lines) + "\n"


def per_task(job, durations):
    """{tid: {agent: [p, e, c]}} for the agents allowed to do each task."""
    out = {}
    for task in job.task_sequence:
        entry = {}
        for agent in AGENTS:
            if agent in task.agent:
                total, p, e, c = durations[agent][task.id]
                assert total == p + e + c
                entry[TANDEM[agent]] = [int(p), int(e), int(c)]
        out[tid(task.id)] = entry
    return out


def truth(job, sim_seed, schedule_seed):
    import numpy as np
    from control.agents import Agent

    world = Agent(name="Human", job=copy.deepcopy(job), seed=sim_seed, answer_seed=sim_seed)
    tasks = per_task(job, world.task_duration)
    for task in job.task_sequence:
        tasks[tid(task.id)]["human_rejects"] = bool(
            task.universal and not world.task_acceptance[task.id]
        )
    planner = job.task_duration(rand_gen=np.random.default_rng(seed=schedule_seed))
    return {
        "version": 1,
        "source": f"CoBOS authors' code: sim seed {sim_seed}, schedule seed {schedule_seed}",
        "tasks": tasks,
        "planner": {"tasks": per_task(job, planner)},
    }


def truth_text(t):
    """JSON with one task per line, so that a diff of two truth files reads task by task."""
    def block(tasks):
        rows = [f'  {json.dumps(k)}: {json.dumps(v)}' for k, v in tasks.items()]
        return "{\n" + ",\n".join(rows) + "\n}"
    return (
        f'{{"version": 1, "source": {json.dumps(t["source"])},\n'
        f'"tasks": {block(t["tasks"])},\n'
        f'"planner": {{"tasks": {block(t["planner"]["tasks"])}}}}}\n'
    )


def run_episode(args):
    """One episode of their study (run_exp2), with CoBOS's CP-SAT on one worker."""
    checkout, case, dist_seed, schedule_seed, sim_seed, det_job, method = args
    load_authors(checkout)
    from control.agents import Agent
    from control.control_logic import ControlLogic
    from methods import DynamicAllocation, MaxDuration, OverlapSchedule, RandomAllocation
    from ortools.sat.python import cp_model

    def one_worker(self):
        solver = cp_model.CpSolver()
        solver.parameters.num_search_workers = 1
        solver.parameters.random_seed = self.seed
        solver.parameters.max_time_in_seconds = 10.0
        solver.parameters.search_branching = cp_model.AUTOMATIC_SEARCH
        return solver

    OverlapSchedule.set_solver = one_worker
    cls = {"cobos": OverlapSchedule, "md": MaxDuration, "da": DynamicAllocation,
           "ra": RandomAllocation}[method]
    job = make_job(case, dist_seed)
    agents = [
        Agent(name=n, job=copy.deepcopy(job), seed=sim_seed, answer_seed=sim_seed)
        for n in ("Human", "Robot")
    ]
    if det_job:
        job = agents[0]._get_deterministic_job()
    planner = cls(job=job, seed=schedule_seed)
    planner.prepare()
    _, stats = ControlLogic(job=job, agents=agents, method=planner).run(experiments=True)
    not_optimal = 0
    if method == "cobos":
        for runs in stats["solver"]:
            not_optimal += sum(1 for r in runs if r["status"] != "OPTIMAL")
    return (case, dist_seed, schedule_seed, sim_seed, det_job, method,
            stats["final_makespan"], stats["initial_makespan"], not_optimal)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkout", help="a checkout of the CoBOS authors' code")
    ap.add_argument("out", help="output directory")
    ap.add_argument("--cases", default="1-8")
    ap.add_argument("--dist-seeds", default="0-4")
    ap.add_argument("--sim-seeds", default="0")
    ap.add_argument("--schedule-seeds", default="1-4")
    ap.add_argument("--det-job", choices=["both", "true", "false"], default="both")
    ap.add_argument("--run", default="", help="their methods to run: cobos,md,da,ra")
    ap.add_argument("--jobs", type=int, default=2, help="episodes run at once")
    args = ap.parse_args()

    load_authors(args.checkout)
    commit = commit_of(args.checkout)
    os.makedirs(args.out, exist_ok=True)
    cases, dists = ranges(args.cases), ranges(args.dist_seeds)
    sims, scheds = ranges(args.sim_seeds), ranges(args.schedule_seeds)
    det = {"both": [False, True], "true": [True], "false": [False]}[args.det_job]
    for case in cases:
        for d in dists:
            job = make_job(case, d)
            with open(os.path.join(args.out, f"case{case}-d{d}.toml"), "w") as f:
                f.write(task_file(job, case, d, commit))
            for s in sims:
                for k in scheds:
                    path = os.path.join(args.out, f"case{case}-d{d}-sim{s}-sched{k}.json")
                    with open(path, "w") as f:
                        f.write(truth_text(truth(job, s, k)))
    print(f"wrote {len(cases) * len(dists)} task files and "
          f"{len(cases) * len(dists) * len(sims) * len(scheds)} truth files to {args.out} "
          f"(their code at {commit})")
    methods = [m for m in args.run.split(",") if m]
    if not methods:
        return
    todo = [
        (args.checkout, c, d, k, s, dj, m)
        for c in cases for d in dists for s in sims for k in scheds for dj in det for m in methods
    ]
    path = os.path.join(args.out, "authors.csv")
    fresh = not os.path.exists(path)
    with open(path, "a", newline="") as f, multiprocessing.Pool(args.jobs) as pool:
        out = csv.writer(f)
        if fresh:
            out.writerow(["case", "dist_seed", "schedule_seed", "sim_seed", "det_job", "method",
                          "final_makespan", "initial_makespan", "not_optimal"])
        for n, row in enumerate(pool.imap(run_episode, todo), 1):
            out.writerow([str(x).lower() if isinstance(x, bool) else x for x in row])
            f.flush()
            if n % 20 == 0 or n == len(todo):
                print(f"{n}/{len(todo)} episodes", file=sys.stderr)


if __name__ == "__main__":
    main()
