#!/usr/bin/env python3
"""Lists C++ function bodies longer than N lines (default 150) in .cc files outside tests/
(issue 28: `scripts/long_functions.py 150`; `scripts/long_functions.py 0 tools` lists every
Run* with its length). Usage: long_functions.py [N] [dir...] (default dirs: src envs agents
tools python).

A function is a top-level-or-namespace-level brace block whose opening line looks like a
definition (ends with ')' ... '{', not class/struct/namespace/enum/lambda-assignment).
Counts lines from the signature's first line to the closing brace."""
import os, re, sys

LIMIT = int(sys.argv[1]) if len(sys.argv) > 1 else 150
ROOTS = sys.argv[2:] or ['src', 'envs', 'agents', 'tools', 'python']

def strip(line):
    line = re.sub(r'"(\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(\\.|[^'\\])*'", "''", line)
    return line.split('//')[0]

def scan(path):
    out = []
    lines = open(path, errors='replace').read().split('\n')
    depth = 0; stack = []  # (kind, start_line, name)
    for i, raw in enumerate(lines):
        s = strip(raw)
        for ch in s:
            if ch == '{':
                kind = 'block'; name = ''
                if all(k == 'ns' for k, _, _ in stack):
                    # find the header: this line and the lines above up to a ';' or '}' or blank
                    j = i; hdr = s[:s.index('{')] if '{' in s else s
                    while j > 0 and not re.search(r'[;}]\s*$|^\s*$|^\s*#', strip(lines[j-1])) and ')' not in hdr.split('(')[0] and hdr.count('(') == 0:
                        j -= 1; hdr = strip(lines[j]) + ' ' + hdr
                    # extend upward for multi-line signatures
                    while j > 0 and hdr.count('(') < hdr.count(')'):
                        j -= 1; hdr = strip(lines[j]) + ' ' + hdr
                    if re.match(r'\s*(namespace|extern)\b', hdr): kind = 'ns'
                    elif re.search(r'\b(class|struct|enum|union)\b', hdr.split('(')[0]): kind = 'ns'  # class bodies: members counted inside
                    elif '(' in hdr and not re.search(r'=\s*$', hdr.split('{')[0]):
                        kind = 'fn'
                        m = re.search(r'([~\w:]+)\s*\(', hdr)
                        name = m.group(1) if m else '?'
                    start = j
                else:
                    start = i
                stack.append((kind, start, name))
            elif ch == '}':
                if stack:
                    kind, start, name = stack.pop()
                    if kind == 'fn':
                        n = i - start + 1
                        if n > LIMIT: out.append((n, path, start + 1, name))
    return out

res = []
for r in ROOTS:
    for dp, _, fs in os.walk(r):
        for f in fs:
            if f.endswith('.cc'): res += scan(os.path.join(dp, f))
for n, p, l, name in sorted(res, reverse=True):
    print(f'{n:5d}  {p}:{l}  {name}')
