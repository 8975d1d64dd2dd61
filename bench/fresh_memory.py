"""What new memory costs a fresh process on this machine: the floor under a first batch.

A first ``kinematics_batch`` of N states writes N rows into memory the process has never
touched. Each run here is a new Python process that does only that with numpy,
``np.empty((N, DOUBLES)).fill(1.0)``, and reports its wall and CPU time, the kernel (system)
part, the minor page faults and the transparent huge pages it got. Defaults: Panda's
batch, 100,000 rows of 166 doubles (133 MB).

    .venv/bin/python bench/fresh_memory.py [--runs 8] [--rows 100000] [--doubles 166]

On a machine where the hypervisor reclaims the guest's free memory (free page reporting,
DAMON), the same call costs several times more in some processes than in others: the
kernel time changes, not the page faults. docs/benchmarks.md (the first-batch rows) gives
a run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

_CHILD = """
import json, resource, sys, time
import numpy as np
rows, doubles = int(sys.argv[1]), int(sys.argv[2])
before = resource.getrusage(resource.RUSAGE_SELF)
wall, cpu = time.perf_counter(), time.process_time()
block = np.empty((rows, doubles))
block.fill(1.0)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
after = resource.getrusage(resource.RUSAGE_SELF)
with open("/proc/self/smaps_rollup") as smaps:
    huge_kb = next((int(line.split()[1]) for line in smaps if line.startswith("AnonHugePages")),
                   0)
print(json.dumps({"wall_ms": wall * 1e3, "cpu_ms": cpu * 1e3,
                  "system_ms": (after.ru_stime - before.ru_stime) * 1e3,
                  "minor_faults": after.ru_minflt - before.ru_minflt, "huge_mb": huge_kb / 1024}))
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--rows", type=int, default=100_000)
    parser.add_argument("--doubles", type=int, default=166)
    args = parser.parse_args(argv)
    size_mb = args.rows * args.doubles * 8 / 1e6
    print(f"np.empty(({args.rows}, {args.doubles})).fill(1.0), {size_mb:.0f} MB, "
          f"a new process each:")
    cpus = []
    for run in range(1, args.runs + 1):
        out = subprocess.run([sys.executable, "-c", _CHILD, str(args.rows), str(args.doubles)],
                             capture_output=True, text=True, check=True).stdout
        r = json.loads(out)
        cpus.append(r["cpu_ms"])
        print(f"run {run}: wall {r['wall_ms']:.1f} ms, CPU {r['cpu_ms']:.1f} ms (system "
              f"{r['system_ms']:.0f} ms), {r['minor_faults']} minor faults, huge pages "
              f"{r['huge_mb']:.0f} MB")
    print(f"CPU: min {min(cpus):.1f}, median {statistics.median(cpus):.1f}, "
          f"max {max(cpus):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
