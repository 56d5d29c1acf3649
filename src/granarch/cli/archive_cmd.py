"""``granarch archive``: what an archive is, and copy, move, verify, truncate, pack."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import say

ACTIONS = {
    "info": "say what an archive is: kind, form (head + folder, or packed), records, id",
    "verify": "check every stored byte against its checksum; exit 1 naming the first bad "
              "record",
    "copy": "copy an archive (head and data) as an independent archive",
    "move": "move an archive (head and data together)",
    "truncate": "keep the first K records (after verify found a bad one)",
    "pack": "make an archive one ordinary HDF5 file (done when a run finishes)",
}


def add(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, help_ in ACTIONS.items():
        q = sub.add_parser(name, help=help_, description=help_)
        q.add_argument("archive", metavar="ARCHIVE", help="run or silo archive (.h5)")
        if name in ("copy", "move"):
            q.add_argument("destination", metavar="DEST", help="the new archive (.h5)")
            q.add_argument("--overwrite", action="store_true",
                           help="replace DEST if it exists (default: refuse and exit 2)")
        if name == "truncate":
            q.add_argument("--to", type=int, required=True, metavar="K",
                           help="records to keep (0 .. the records stored)")


def run(args) -> int:
    from ..io import manage

    path = Path(args.archive)
    if not path.is_file():
        raise FileNotFoundError(f"archive {path} not found")
    action = args.action
    if action == "info":
        row = manage.archive_info(path).iloc[0]
        for k, v in row.items():
            print(f"{k:>15}  {v}")
        return 0
    if action == "verify":
        bad = manage.verify(path)
        info = manage.archive_info(path).iloc[0]
        if not info["checksums"]:
            say(args, f"{path}: written before archives had checksums: nothing to verify")
            return 0
        if bad is None:
            say(args, f"{path}: all {info['records']} records, the head and the checkpoint match "
                "their checksums")
            return 0
        kept = (f"records 0..{bad - 1} do: keep them" if bad else
                "no record before it: keep the head and the start")
        print(f"{path}: record {bad} does not match its checksum; {kept} with `granarch "
              f"archive truncate {path} --to {bad}`")
        return 1
    if action in ("copy", "move"):
        fn = manage.copy if action == "copy" else manage.move
        dst = fn(path, args.destination, overwrite=args.overwrite)
        say(args, f"{'copied' if action == 'copy' else 'moved'} {path} -> {dst}")
        return 0
    if action == "truncate":
        manage.truncate(path, args.to)
        say(args, f"{path}: kept the first {args.to} records (it can be read, not resumed)")
        return 0
    if manage.pack(path):
        say(args, f"{path}: packed into one HDF5 file")
    else:
        say(args, f"{path}: already packed")
    return 0
