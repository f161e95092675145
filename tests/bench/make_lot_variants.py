#!/usr/bin/python3
"""Larger lots made from a generated one, for the batch's scaling runs (docs/benchmarks.md,
"Batch" and "Issue 15, twelfth session"). The samples are copied as they are; each copy gets its
own `# seed:` line (seed + j x 10,000,000 for copy j), so the store sees distinct trials (their
content keys differ) with the same samples, and identification does the same work on each.

  make_lot_variants.py copies SRC DST K
      every trial of SRC K times: DST/trial-NNNNN-j.csv, j = 0..K-1 (copy 0 is the file itself)
  make_lot_variants.py short SRC DST ROWS K [--bad]
      the same with only the first ROWS samples of each trial (a folder of many short trials);
      with --bad, one more file named .csv that is not a trial (a PNG's first bytes), which
      `rapid batch` must report on one line and go on past
  make_lot_variants.py serials SRC DST MOTORS K
      the first MOTORS x K trials of SRC as they are but for their `# motor_serial:` line: K
      trials each of motors QA-000 ... (a lot of many motors, for the lot summary's table)

SRC is a folder of trial CSVs such as `batch_bench generate` writes (a lot made by
tests/bench/batch_bench.sh). DST must not exist. Prints what it wrote.
"""
import os
import sys

SEED_STEP = 10_000_000
PNG_HEAD = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x10\x00\x00\x00\x10\x08\x02\x00\x00\x00"


def die(message):
    print(f"make_lot_variants.py: {message}", file=sys.stderr)
    sys.exit(2)


def split_trial(path):
    """The comment lines (with the column header) and the sample lines of a trial, as bytes."""
    with open(path, "rb") as f:
        lines = f.read().splitlines(keepends=True)
    head_end = 0
    while head_end < len(lines) and lines[head_end].startswith(b"#"):
        head_end += 1
    if head_end == len(lines) or not lines[head_end].startswith(b"time_s"):
        die(f"{path}: not a trial file (no column header after the comments)")
    return lines[: head_end + 1], lines[head_end + 1 :]


def with_seed(head, copy, path):
    if copy == 0:
        return head
    out = []
    found = False
    for line in head:
        if line.startswith(b"# seed:"):
            seed = int(line.split(b":", 1)[1])
            line = b"# seed: %d\n" % (seed + copy * SEED_STEP)
            found = True
        out.append(line)
    if not found:
        die(f"{path}: no '# seed:' line to make distinct copies with")
    return out


def with_serial(head, serial, path):
    out = [b"# motor_serial: %s\n" % serial if line.startswith(b"# motor_serial:") else line
           for line in head]
    if out == head:
        die(f"{path}: no '# motor_serial:' line to relabel")
    return out


def lot_files(src, dst):
    """SRC's trial files, sorted, once SRC is a folder with some and DST does not exist yet."""
    if not os.path.isdir(src):
        die(f"{src}: not a folder")
    if os.path.exists(dst):
        die(f"{dst}: exists already (choose a new folder)")
    sources = sorted(f for f in os.listdir(src) if f.endswith(".csv"))
    if not sources:
        die(f"{src}: no .csv files")
    return sources


def serials(src, dst, motors, trials):
    sources = lot_files(src, dst)
    if len(sources) < motors * trials:
        die(f"{src}: {len(sources)} trials, fewer than {motors} x {trials}")
    # Written into a temporary folder renamed at the end, as below.
    partial = dst.rstrip("/") + ".partial"
    os.makedirs(partial)
    samples = 0
    for i, name in enumerate(sources[: motors * trials]):
        path = os.path.join(src, name)
        head, body = split_trial(path)
        with open(os.path.join(partial, name), "wb") as f:
            f.writelines(with_serial(head, b"QA-%03d" % (i // trials), path))
            f.writelines(body)
        samples += len(body)
    os.rename(partial, dst)
    print(f"{dst}: {motors * trials} files of {motors} motors, {samples} samples")
    return 0


def main(argv):
    if len(argv) == 5 and argv[0] == "serials":
        src, dst = argv[1], argv[2]
        try:
            motors, trials = int(argv[3]), int(argv[4])
        except ValueError as e:
            die(f"not a number: {e}")
        if motors < 1 or trials < 1:
            die("MOTORS and K must be at least 1")
        return serials(src, dst, motors, trials)
    if len(argv) < 4 or argv[0] not in ("copies", "short"):
        print(__doc__, file=sys.stderr)
        return 2
    mode, src, dst = argv[0], argv[1], argv[2]
    try:
        if mode == "copies":
            if len(argv) != 4:
                die("copies SRC DST K")
            rows, copies, bad = None, int(argv[3]), False
        else:
            if len(argv) not in (5, 6) or (len(argv) == 6 and argv[5] != "--bad"):
                die("short SRC DST ROWS K [--bad]")
            rows, copies, bad = int(argv[3]), int(argv[4]), len(argv) == 6
    except ValueError as e:
        die(f"not a number: {e}")
    if copies < 1 or (rows is not None and rows < 1):
        die("K and ROWS must be at least 1")
    sources = lot_files(src, dst)
    # Written into a temporary folder renamed at the end: an interrupted run leaves no half lot
    # under DST.
    partial = dst.rstrip("/") + ".partial"
    os.makedirs(partial)
    files = samples = 0
    for name in sources:
        path = os.path.join(src, name)
        head, body = split_trial(path)
        if rows is not None:
            body = body[:rows]
        stem = name[: -len(".csv")]
        for j in range(copies):
            with open(os.path.join(partial, f"{stem}-{j}.csv"), "wb") as f:
                f.writelines(with_seed(head, j, path))
                f.writelines(body)
            files += 1
            samples += len(body)
    if bad:
        with open(os.path.join(partial, f"{sources[len(sources) // 2][:-4]}-photo.csv"), "wb") as f:
            f.write(PNG_HEAD)
        files += 1
    os.rename(partial, dst)
    print(f"{dst}: {files} files, {samples} samples" + (", 1 not a trial" if bad else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
