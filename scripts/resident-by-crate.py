#!/usr/bin/env python3
"""Which code of an executable a running process holds resident, by crate.

Usage: scripts/resident-by-crate.py PID [ROWS]

Reads the process's mappings of its own executable (/proc/PID/maps), which
of their pages are present (/proc/PID/pagemap: bit 63 of each page's entry),
and the executable's symbols (`nm -C -S`), then charges each present page
to the crate whose symbols cover most of it (the first path segment of the
demangled name). Pages of no symbol are charged to their ELF section.
Prints MiB per crate, largest first: what `dodger bench memory` calls the
binary part of a service's RSS, taken apart. Needs binutils (nm, readelf)
and the right to read the process's pagemap (its owner or root).
"""

import bisect
import collections
import os
import re
import struct
import subprocess
import sys

PAGE = os.sysconf("SC_PAGE_SIZE")


def executable_mappings(pid):
    """(start, end, file offset) of each mapping of the process's executable."""
    exe = os.path.realpath(f"/proc/{pid}/exe")
    out = []
    with open(f"/proc/{pid}/maps") as maps:
        for line in maps:
            fields = line.split()
            if len(fields) >= 6 and fields[5] == exe:
                start, end = (int(x, 16) for x in fields[0].split("-"))
                out.append((start, end, int(fields[2], 16)))
    return exe, out


def symbols(exe):
    """Sorted (address, size, crate) of every sized symbol."""
    listing = subprocess.run(
        ["nm", "-C", "-S", "--defined-only", exe], capture_output=True, text=True, check=True
    ).stdout
    out = []
    for line in listing.splitlines():
        fields = line.split(None, 3)
        if len(fields) < 4:
            continue
        try:
            address, size = int(fields[0], 16), int(fields[1], 16)
        except ValueError:
            continue
        crate = re.match(r"^[<_&*\s]*(?:mut\s+)?([A-Za-z_][A-Za-z0-9_]*)", fields[3])
        out.append((address, size, crate.group(1) if crate else fields[3][:24]))
    out.sort()
    return out


def sections(exe):
    """(address, size, name) of each allocated ELF section."""
    listing = subprocess.run(
        ["readelf", "-S", "-W", exe], capture_output=True, text=True, check=True
    ).stdout
    out = []
    for line in listing.splitlines():
        m = re.match(r"\s*\[\s*\d+\]\s+(\S+)\s+\S+\s+([0-9a-f]+)\s+[0-9a-f]+\s+([0-9a-f]+)", line)
        if m and int(m.group(2), 16):
            out.append((int(m.group(2), 16), int(m.group(3), 16), m.group(1)))
    return out


def main():
    pid = int(sys.argv[1])
    rows = int(sys.argv[2]) if len(sys.argv) > 2 else 25
    exe, mappings = executable_mappings(pid)
    if not mappings:
        sys.exit(f"process {pid} maps no executable of its own")
    load_bias = min(start - offset for start, _, offset in mappings)
    syms = symbols(exe)
    starts = [s[0] for s in syms]
    secs = sections(exe)
    charged = collections.Counter()
    with open(f"/proc/{pid}/pagemap", "rb") as pagemap:
        for start, end, _ in mappings:
            for page in range(start, end, PAGE):
                pagemap.seek(page // PAGE * 8)
                if not struct.unpack("Q", pagemap.read(8))[0] >> 63:
                    continue
                lo = page - load_bias
                hi = lo + PAGE
                cover = collections.Counter()
                i = bisect.bisect_right(starts, hi) - 1
                # Symbols starting up to 1 MiB before the page may reach into it.
                while i >= 0 and syms[i][0] > lo - (1 << 20):
                    address, size, crate = syms[i]
                    overlap = min(address + size, hi) - max(address, lo)
                    if overlap > 0:
                        cover[crate] += overlap
                    i -= 1
                if cover:
                    charged[cover.most_common(1)[0][0]] += PAGE
                else:
                    name = next((n for a, s, n in secs if a < hi and lo < a + s), "?")
                    charged[name] += PAGE
    total = sum(charged.values())
    print(f"{exe}: {total / 2**20:.2f} MiB resident in process {pid}")
    for crate, size in charged.most_common(rows):
        print(f"{size / 2**20:7.2f} MiB  {crate}")


if __name__ == "__main__":
    main()
