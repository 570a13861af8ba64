#!/usr/bin/env python3
"""One-shot plans against closed-loop drives of the same CommonRoad planning problems.

Reads two row files of validate.py (`--json`): one of `primo plan` (the one-shot plan), one of
`primo drive` (validate.py --drive: the executed trajectory of a 10 Hz closed loop). Prints, for
each, how many planning problems CommonRoad's checker finds solved (its goal.is_reached with the
orientation read from the velocity vector, feasible, obstacle-free, valid_solution), and every
problem on which the two differ. Exit status 1 when the closed loop meets the goal on fewer
problems than the one-shot plans do, else 0.

Usage: compare.py PLAN_ROWS.json DRIVE_ROWS.json
"""

import json
import sys

KEYS = ["goal_vector", "feasible", "obstacle_free", "boundary_free", "valid_vector"]


def counts(rows):
    return {k: sum(1 for r in rows if r.get(k)) for k in KEYS}


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    plan, drive = (json.load(open(p)) for p in sys.argv[1:3])
    cp, cd = counts(plan), counts(drive)
    print(f"{'':10} " + " ".join(f"{k:>14}" for k in KEYS) + f" of {len(plan)} problems")
    for name, c in (("one-shot", cp), ("closed", cd)):
        print(f"{name:10} " + " ".join(f"{c[k]:>14}" for k in KEYS))
    by = {(r["file"], r["problem"]): r for r in drive}
    for r in plan:
        d = by.get((r["file"], r["problem"]), {})
        if any(r.get(k) != d.get(k) for k in KEYS):
            print(f"differs: {r['file']} {r['problem']}: one-shot "
                  + ", ".join(f"{k} {r.get(k)}" for k in KEYS) + "; closed loop "
                  + ", ".join(f"{k} {d.get(k)}" for k in KEYS)
                  + (f" ({(d.get('primo_problems') or [''])[0]})" if d.get("primo_problems") else ""))
    if cd["goal_vector"] < cp["goal_vector"]:
        print(f"BROKEN: the closed loop meets the goal on {cd['goal_vector']} problems, the "
              f"one-shot plans on {cp['goal_vector']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
