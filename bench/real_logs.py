"""`read_nmea` over a collection of real receiver captures, against an
independent parse (tests/_nmea_reference.py).

    python bench/real_logs.py PATH_TO_COLLECTION [--pattern '*.log'] [-v]

e.g. gpsd's regression captures (`test/daemon/*.log` of a gpsd checkout).
For each file: the independent parse's fix count; the plain call
`sj.read_nmea(path)`'s outcome: read (and whether its fix count equals the
parse), refused with the reason (`LogFormatError`), or a traceback (any
other exception: there must be none). A file whose parse finds fewer than 2
fixes holds no fixes to read. The summary counts read / refused by reason /
no fixes, and whether any simulated or manual fix was returned.
"""

import argparse
import collections
import glob
import os
import re
import sys
import time
import traceback
import warnings

import numpy as np

sys.path.insert(
    0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests")
)
from _nmea_reference import reference_fixes  # noqa: E402

import schuler_jax as sj  # noqa: E402


def _reason(err: sj.LogFormatError) -> str:
    """The kind of a refusal, for the summary."""
    r = err.reason
    for pattern, kind in (
        (r"^\d+ fixes; need", "fewer than 2 fixes"),
        (r"backward timestamp", "backward time"),
        (r"repeated timestamp", "repeated time"),
        (r"disagrees with", "sentences of one fix disagree"),
        (r"gap of", "gap longer than max_gap"),
        (r"is not|not one of", "malformed field"),
    ):
        if re.search(pattern, r):
            return kind
    return r[:40]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("collection")
    ap.add_argument("--pattern", default="*.log")
    ap.add_argument("-v", "--verbose", action="store_true", help="one line per file")
    args = ap.parse_args(argv)
    files = sorted(glob.glob(os.path.join(args.collection, args.pattern)))
    if not files:
        print(f"no files matching {args.pattern} in {args.collection}")
        return 1
    rows = []
    t0 = time.perf_counter()
    for path in files:
        ref = reference_fixes(path)
        row = {"file": os.path.basename(path), "ref": ref.count, "sim": ref.simulated}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", sj.SkippedLinesWarning)
                log = sj.read_nmea(path)
        except sj.LogFormatError as err:
            row |= {"outcome": "refused", "why": _reason(err), "text": err.reason}
        except Exception as err:  # noqa: BLE001 - a traceback is what we count
            row |= {
                "outcome": "traceback",
                "why": type(err).__name__,
                "text": traceback.format_exc(limit=2),
            }
        else:
            q = log.quality
            fake = q is not None and bool(np.any(np.isin(q, (7.0, 8.0))))
            row |= {
                "outcome": "read",
                "n": len(log),
                "equal": len(log) == ref.count,
                "fake": fake,
                "span": float(log.times[-1]),
            }
        rows.append(row)
    wall = time.perf_counter() - t0

    if args.verbose:
        for r in rows:
            if r["outcome"] == "read":
                mark = "==" if r["equal"] else "!="
                what = f"read {r['n']:5d} {mark} parse {r['ref']:5d}, {r['span']:.0f} s"
            else:
                what = f"{r['outcome']} (parse {r['ref']}): {r['text'][:110]}"
            print(f"{r['file']:38s} {what}")
        print()

    holds = [r for r in rows if r["ref"] >= 2]
    read = [r for r in holds if r["outcome"] == "read"]
    equal = [r for r in read if r["equal"]]
    refused = collections.Counter(r["why"] for r in holds if r["outcome"] == "refused")
    empty = [r for r in rows if r["ref"] < 2]
    empty_why = collections.Counter(
        r["why"] if r["outcome"] != "read" else "read (!)" for r in empty
    )
    tracebacks = [r for r in rows if r["outcome"] == "traceback"]
    fakes = [r for r in rows if r.get("fake")]
    sims = [r for r in rows if r["sim"]]
    print(f"{len(rows)} files ({wall:.1f} s)")
    print(f"  hold >= 2 fixes (independent parse): {len(holds)}")
    print(
        f"    read by the plain call:            {len(read)} "
        f"({100 * len(read) / max(len(holds), 1):.1f} %), fix count equal to the "
        f"parse: {len(equal)} ({100 * len(equal) / max(len(holds), 1):.1f} %)"
    )
    for why, n in refused.most_common():
        print(f"    refused, {why + ':':32s}{n}")
    print(f"  hold < 2 fixes:                      {len(empty)}")
    for why, n in empty_why.most_common():
        print(f"    {why + ':':38s}{n}")
    print(f"  tracebacks:                          {len(tracebacks)}")
    print(
        f"  captures with simulated/manual GGA:  {len(sims)}; returned as fixes: "
        f"{len(fakes)}"
    )
    for r in tracebacks:
        print(r["file"], r["text"])
    return 1 if tracebacks or fakes else 0


if __name__ == "__main__":
    sys.exit(main())
