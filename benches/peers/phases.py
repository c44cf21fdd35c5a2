#!/usr/bin/env python3
"""Attribute perf samples of fexdem to the engine function they run in.

rayon closures are inlined into rayon's generic `consume_iter`, so perf's own
symbols do not say which loop a sample is in. This reads the sampled
addresses (`perf script -F ip,dso`, recorded without -g), expands each with
`addr2line -f -i -C` into its chain of inlined frames, and charges the sample
to the outermost frame that is fexdem's own code (a function of src/), e.g.
`DemSystem::pair_forces::{{closure}}` or `integrate::kick`. Samples outside
the fexdem binary are grouped by library (kernel, libc, libm).

usage: phases.py perf.data fexdem_binary [top]
"""

import collections
import os
import re
import subprocess
import sys


def samples(perf_data, binary):
    """(dso, address) per sample; fexdem's addresses as ELF virtual addresses."""
    text = subprocess.run(["perf", "script", "-i", perf_data, "-F", "ip,dso", "--show-mmap-events"],
                          capture_output=True, text=True, check=True).stdout
    maps, out = [], []
    mmap = re.compile(r"\[0x([0-9a-f]+)\(0x([0-9a-f]+)\) @ 0x([0-9a-f]+) .*\]: r-xp (\S+)$")
    for line in text.splitlines():
        m = mmap.search(line)
        if m:
            if m.group(4) == binary:
                maps.append((int(m.group(1), 16), int(m.group(2), 16), int(m.group(3), 16)))
            continue
        words = line.split()
        if len(words) == 2 and words[1].startswith("("):
            dso, ip = words[1].strip("()"), int(words[0], 16)
            if dso == binary:
                ip = to_vaddr(ip, maps, binary)
            out.append((dso, ip))
    return out


def load_segments(binary):
    """(file offset, vaddr, size) of the executable LOAD segments (readelf)."""
    text = subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True, check=True).stdout
    segments = []
    for line in text.splitlines():
        w = line.split()
        if w[:1] == ["LOAD"] and "E" in w[6:-1]:
            segments.append((int(w[1], 16), int(w[2], 16), int(w[4], 16)))
    return segments


SEGMENTS = {}


def to_vaddr(ip, maps, binary):
    """Runtime address -> ELF virtual address (for addr2line)."""
    segments = SEGMENTS.setdefault(binary, load_segments(binary))
    for start, size, pgoff in maps:
        if start <= ip < start + size:
            offset = ip - start + pgoff
            for seg_offset, vaddr, seg_size in segments:
                if seg_offset <= offset < seg_offset + seg_size:
                    return offset - seg_offset + vaddr
    return ip


def own_frame(binary, ips):
    """{ip: name of the outermost inlined frame from fexdem's src/}."""
    result = subprocess.run(["addr2line", "-f", "-i", "-C", "-a", "-e", binary] + ips,
                            capture_output=True, text=True, check=True).stdout.splitlines()
    frames, current, chains = {}, None, {}
    k = 0
    while k < len(result):
        line = result[k]
        if line.startswith("0x"):
            current = line
            chains[current] = []
            k += 1
            continue
        function, location = line, result[k + 1] if k + 1 < len(result) else ""
        chains[current].append((function, location))
        k += 2
    for ip, address in zip(ips, chains):
        chain = chains[address]
        own = [f for f, loc in chain if "/src/" in loc and "/rustc/" not in loc and "/.cargo/" not in loc]
        if own:
            name = own[-1]
        else:
            name = chain[-1][0] if chain else "?"
        frames[ip] = simplify(name)
    return frames


def simplify(name):
    """Drop generic arguments and the crate prefix of a demangled name."""
    depth, out = 0, []
    for c in name:
        if c == "<":
            depth += 1
        elif c == ">":
            depth -= 1
        elif depth == 0:
            out.append(c)
    name = "".join(out)
    for prefix in ("fexdem::dem::", "fexdem::"):
        if name.startswith(prefix):
            name = name[len(prefix):]
    return name.replace("::{{closure}}", " (closure)")


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    perf_data, binary = sys.argv[1], sys.argv[2]
    top = int(sys.argv[3]) if len(sys.argv) > 3 else 15
    binary = os.path.abspath(binary)
    all_samples = samples(perf_data, binary)
    own_ips = sorted({hex(ip) for dso, ip in all_samples if dso == binary})
    frames = own_frame(binary, own_ips) if own_ips else {}
    counts = collections.Counter()
    for dso, ip in all_samples:
        counts[frames[hex(ip)] if dso == binary else dso.rsplit("/", 1)[-1]] += 1
    total = sum(counts.values())
    print(f"| share | where ({total} samples) |")
    print("|---:|---|")
    for name, count in counts.most_common(top):
        print(f"| {100.0 * count / total:.1f} % | `{name}` |")


if __name__ == "__main__":
    main()
