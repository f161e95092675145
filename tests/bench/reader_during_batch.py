#!/usr/bin/python3
"""A reader that holds its snapshots while `rapid batch` writes (docs/benchmarks.md, "Issue 15,
fifteenth session"): for SECONDS, read transactions on DB, each open HOLD_MS after its query, so
that the checkpoints behind it copy only part of the log. Prints how many it made; exit 1 if any
failed. Usage: reader_during_batch.py DB SECONDS HOLD_MS. Start it, then the batch into the same
database:

  tests/bench/reader_during_batch.py /tmp/cc.db 4 30 & build/app/rapid batch LOT --db /tmp/cc.db ...
"""
import sqlite3
import sys
import time


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    path, seconds, hold_ms = argv[0], float(argv[1]), float(argv[2])
    reads = failures = 0
    end = time.time() + seconds
    while time.time() < end:
        try:
            c = sqlite3.connect(path, timeout=30)
            c.execute("BEGIN")
            c.execute("SELECT count(*), sum(length(source_z)) FROM trials").fetchone()
            time.sleep(hold_ms / 1000.0)  # the snapshot held
            c.execute("COMMIT")
            c.close()
            reads += 1
        except sqlite3.Error as e:
            print(f"reader_during_batch: {e}", file=sys.stderr)
            failures += 1
    print(f"reader_during_batch: {reads} read transactions, {failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
