"""Entry point of scripts/bench-peers (see that script for usage)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main():
    ap = argparse.ArgumentParser(prog="bench-peers")
    ap.add_argument("--quick", action="store_true", help="small cases only")
    ap.add_argument("--daisy", action="store_true", help="only the DaISy peer fits")
    ap.add_argument("--limit", type=float, default=300.0, help="time limit per peer and case, s")
    ap.add_argument("--out-dir", default=str(Path(__file__).resolve().parent.parent / "results"))
    args = ap.parse_args()
    import daisy

    daisy.run(args.limit, args.out_dir)
    if args.daisy:
        return


if __name__ == "__main__":
    main()
