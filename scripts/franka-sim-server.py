#!/usr/bin/env python3
"""Runs franka-sim's server (its own `run-franka-sim-server`, same arguments).

FRANKA_SIM_MAX_JOINT_ACCELERATION=A (rad/s^2) makes the simulated robot stricter than the FR3:
it then aborts any motion whose commanded joint acceleration exceeds A on some joint, as a real
robot aborts one that breaks its own limits. The tests use it to have the robot reject a motion
that the client's checks (against the FR3's 10 rad/s^2) let through. The limit is a module
constant of franka-sim 1.1.7's checker, read at every check, so it is replaced before the server
starts.
"""

import os
import sys

from franka_sim.limits import checker, tables
from franka_sim.run_server import main

value = os.environ.get("FRANKA_SIM_MAX_JOINT_ACCELERATION")
if value:
    limit = float(value)
    if not limit > 0.0:
        sys.exit(f"FRANKA_SIM_MAX_JOINT_ACCELERATION={value}: give a positive number (rad/s^2)")
    tables.MAX_JOINT_ACCELERATION = tuple(limit for _ in range(7))
    checker.MAX_JOINT_ACCELERATION = tables.MAX_JOINT_ACCELERATION
    print(f"franka-sim: joint acceleration limit {limit} rad/s^2", flush=True)

sys.argv[0] = "run-franka-sim-server"
main()
