#!/usr/bin/python3
"""candump-compare.py — compare two `candump -L` logs cycle by cycle.

    tools/candump-compare.py BEFORE.log AFTER.log [--keep-heartbeats] [--overflow N] [--until K]

Frames are grouped by SYNC (COB-ID 0x080): group 0 holds everything before the first SYNC (the
start-up: NMT, SDO, boot-up), group k the SYNC of cycle k and the frames up to the next SYNC. Time
stamps and the interface name are ignored; so are heartbeats (0x701..0x77F, 1 byte, state != 0x00
boot-up), whose place between cycles depends on the wall clock. Within a group the order of the
frames is compared as logged.

Cycle numbers: with a SYNC counter (1-byte SYNC, 1..N, N = --overflow or the largest counter seen
when it wraps) the cycle number is unwrapped from the counters, so that a SYNC candump did not log
(its receive buffer overflows on a loaded machine) does not shift the cycles after it. Such a log
gap is not a difference: a group whose next SYNC is missing, and a group that lacks frames the other
log's group has (a sub-sequence of it), are counted as "not comparable (frames missing in a log)".
Without a counter the k-th SYNC logged is cycle k.

Prints "identical N cycles" (exit 0) or the first differing cycle with both groups' frames (exit 1),
the number of identical, differing and not comparable cycles, and whether the frame ids and lengths
alone (not the data) agree in the differing ones.
"""
import argparse
import re
import sys

LINE = re.compile(r"^\((?P<t>[0-9.]+)\)\s+(?P<iface>\S+)\s+(?P<id>[0-9A-Fa-f]+)#(?P<data>R\d?|[0-9A-Fa-f]*)\s*$")


def read_frames(path, keep_heartbeats):
    frames = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for n, raw in enumerate(f, 1):
            raw = raw.strip()
            if not raw:
                continue
            m = LINE.match(raw)
            if not m:
                sys.exit(f"{path}:{n}: not a candump -L line: {raw!r}")
            ident = m.group("id").upper()
            data = m.group("data").upper()
            std = len(ident) <= 3
            can_id = int(ident, 16)
            if std and not keep_heartbeats and 0x701 <= can_id <= 0x77F and len(data) == 2 and data != "00":
                continue
            frames.append((ident, data, std and can_id == 0x080))
    return frames


def group(frames, overflow):
    """{cycle: (frames, complete)}; cycle 0 = before the first SYNC."""
    syncs = [int(d, 16) for _, d, is_sync in frames if is_sync and len(d) == 2]
    counted = bool(syncs) and len(syncs) == sum(1 for *_, s in frames if s)
    if counted and overflow is None:
        wrapped = any(b < a for a, b in zip(syncs, syncs[1:]))
        overflow = max(syncs) if wrapped else 240
    groups = {0: []}
    order = [0]
    k, prev = 0, None
    for ident, data, is_sync in frames:
        if is_sync:
            if counted:
                c = int(data, 16)
                k = 1 if prev is None else k + ((c - prev - 1) % overflow) + 1
                prev = c
            else:
                k += 1
            groups[k] = []
            order.append(k)
        groups[k].append((ident, data))
    out = {}
    for i, key in enumerate(order):
        nxt = order[i + 1] if i + 1 < len(order) else None
        complete = key == 0 or nxt is None or nxt == key + 1
        out[key] = (groups[key], complete)
    return out


def is_subsequence(short, long):
    it = iter(long)
    return len(short) < len(long) and all(x in it for x in short)


def fmt(g):
    return " ".join(f"{i}#{d}" for i, d in g) if g else "(no frames)"


def shape(g):
    return [(i, len(d)) for i, d in g]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--keep-heartbeats", action="store_true", help="compare heartbeat frames too")
    ap.add_argument("--overflow", type=int, help="SYNC counter overflow value (default: from the logs)")
    ap.add_argument("--until", type=int, metavar="K",
                    help="compare cycles 0..K only (e.g. up to a run-time command whose cycle depends on the "
                         "wall clock, such as the demo's `afc on`)")
    args = ap.parse_args()
    a = group(read_frames(args.before, args.keep_heartbeats), args.overflow)
    b = group(read_frames(args.after, args.keep_heartbeats), args.overflow)
    common = sorted(k for k in set(a) & set(b) if args.until is None or k <= args.until)
    same, differ, gaps = [], [], []
    for k in common:
        (ga, ca), (gb, cb) = a[k], b[k]
        if ga == gb and ca and cb:
            same.append(k)
        elif not ca or not cb or is_subsequence(ga, gb) or is_subsequence(gb, ga):
            gaps.append(k)
        else:
            differ.append(k)
    last_a, last_b = max(a), max(b)
    cycles = len([k for k in common if k > 0])
    upto = min(last_a, last_b) if args.until is None else min(last_a, last_b, args.until)
    span = f"cycles 1..{upto} compared (before logs {last_a}, after {last_b}; {cycles} of them logged in both)"
    start = "start-up identical" if 0 in same else "start-up NOT identical"
    if not differ:
        print(f"identical {len([k for k in same if k > 0])} cycles ({start}); {len(gaps)} of {cycles} not "
              f"comparable (frames missing in a log); {span}")
        return 0
    k = differ[0]
    before_ok = len([x for x in same if 0 < x < k])
    where = "the start-up (before the first SYNC)" if k == 0 else f"cycle {k}"
    print(f"first difference in {where}; {before_ok} cycles before it identical "
          f"({len([x for x in gaps if x < k])} not comparable, frames missing in a log)")
    print(f"  before: {fmt(a[k][0])}")
    print(f"  after:  {fmt(b[k][0])}")
    print(f"in all: {len([x for x in same if x > 0])} identical, {len(differ)} differ, {len(gaps)} not comparable; "
          f"{span}; {start}")
    shape_diff = [x for x in differ if shape(a[x][0]) != shape(b[x][0])]
    if not shape_diff:
        print("the differing cycles have the same frame ids and lengths (only data bytes differ)")
    else:
        print(f"frame ids/lengths differ in {len(shape_diff)} of the differing cycles, first in cycle {shape_diff[0]}")
    return 1


if __name__ == "__main__":
    sys.exit(main())
