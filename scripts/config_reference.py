#!/usr/bin/env python3
"""Writes the key tables of docs/configuration.md from the shipped configs.

Every key of every shipped config (configs/*.toml) is listed under its schema and table,
with its value in each file that sets it and the file's own comment on it (the configs
document every key). The tables go between the markers
    <!-- config-keys:begin --> ... <!-- config-keys:end -->
of docs/configuration.md (replaced atomically); the rest of the page is hand-written.

    /usr/bin/python3 scripts/config_reference.py            # rewrite the block
    /usr/bin/python3 scripts/config_reference.py --check    # exit 1 if it is out of date

Standard library only; a line parser (not a TOML parser), because the comments are the
point. It understands what the shipped configs use: [table], [[table]], key = value with
an optional trailing # comment, and comment-only lines that continue the previous key's
comment (indented past the '=' column) or precede the next key.
"""
import os
import re
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAGE = os.path.join(ROOT, "docs", "configuration.md")
BEGIN = "<!-- config-keys:begin -->"
END = "<!-- config-keys:end -->"

# Which commands read which shipped files (the schema decides what a table means: [av]
# is a list of AVs in a scenario, the AV share and law in an environment).
SCHEMAS = [
    ("Scenario (`vsl simulate`)",
     ["corridor.toml", "riemann_shock.toml", "riemann_rarefaction.toml",
      "riemann_speed_jump.toml", "riemann_moving_bottleneck.toml"]),
    ("Environment and training (`vsl train`, `vsl evaluate`, `vsl analyze`, `vsl bench env`)",
     ["default.toml", "onelane.toml"]),
    ("Planner (`vsl plan`, `vsl bench planner`)", ["planner.toml", "planner_default.toml"]),
    ("Microsimulation (`vsl microsim`; `vsl analyze` reads it too)",
     ["microsim.toml", "microsim_4lane.toml"]),
    ("TSE prediction (`vsl tse`)", ["tse.toml"]),
]

TABLE_RE = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.]+)\s*\]\]?\s*(#.*)?$")
KEY_RE = re.compile(r"^\s*([A-Za-z0-9_]+)\s*=\s*(.*)$")


def split_value(rest):
    """Splits 'value  # comment' at the first # outside a string."""
    in_str = None
    for i, c in enumerate(rest):
        if in_str:
            if c == in_str:
                in_str = None
        elif c in "\"'":
            in_str = c
        elif c == "#":
            return rest[:i].strip(), rest[i + 1:].strip()
    return rest.strip(), ""


def parse(path):
    """Returns [table, key, value, trailing comment, comment block above] in file order."""
    table = ""
    pending = []  # comment lines since the last key or table
    last = None  # [table, key, value, comment] of the previous key line
    eq_col = None
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.rstrip("\n")
            s = line.strip()
            if not s:
                pending = []
                last = None
                continue
            m = TABLE_RE.match(line)
            if m:
                table = m.group(2) + ("[]" if m.group(1) == "[[" else "")
                pending = []
                last = None
                continue
            if s.startswith("#"):
                text = s.lstrip("#").strip()
                indent = len(line) - len(line.lstrip())
                if last is not None and eq_col is not None and indent > eq_col:
                    last[3] = (last[3] + " " + text).strip()
                else:
                    pending.append(text)
                    last = None
                continue
            m = KEY_RE.match(line)
            if not m:
                continue
            value, comment = split_value(m.group(2))
            above = " ".join(pending) if len(pending) <= 3 else ""
            pending = []
            eq_col = line.index("=")
            last = [table, m.group(1), value, comment, above]
            out.append(last)
    return out


def md(text):
    return text.replace("|", "\\|")


def short(value, n=48):
    value = md(value)
    return value if len(value) <= n else value[: n - 3] + "..."


def render():
    lines = []
    for title, files in SCHEMAS:
        lines.append("### " + title)
        lines.append("")
        lines.append("Files: " + ", ".join("`configs/%s`" % f for f in files) + ".")
        lines.append("")
        tables = {}  # table -> key -> {"values": [(file, value)], "comment", "above"}
        order = []
        for f in files:
            name = f.replace(".toml", "")
            for table, key, value, comment, above in parse(os.path.join(ROOT, "configs", f)):
                if table not in tables:
                    tables[table] = {}
                    order.append(table)
                e = tables[table].setdefault(key, {"values": [], "comment": "", "above": ""})
                e["values"].append((name, value))
                if comment and not e["comment"]:
                    e["comment"] = comment
                if above and not e["above"]:
                    e["above"] = "(%s, the comment above the key:) %s" % (name, above)
        for table in order:
            name = table[:-2] if table.endswith("[]") else table
            head = ("`[[%s]]` (array of tables)" % name) if table.endswith("[]") else ("`[%s]`" % name)
            lines.append("#### " + head)
            lines.append("")
            lines.append("| key | shipped value (files) | meaning (the file's comment) |")
            lines.append("|---|---|---|")
            for key, e in tables[table].items():
                by_value = {}  # value -> files, in file order
                for f, v in e["values"]:
                    by_value.setdefault(v, [])
                    if f not in by_value[v]:
                        by_value[v].append(f)
                items = ["`%s` (%s)" % (short(v), ", ".join(fs)) for v, fs in by_value.items()]
                if len(items) > 4:
                    items = items[:4] + ["... (%d more values)" % (len(items) - 4)]
                meaning = e["comment"] or e["above"] or "—"
                lines.append("| `%s` | %s | %s |" % (key, "; ".join(items), md(meaning)))
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def main():
    check = "--check" in sys.argv[1:]
    with open(PAGE, encoding="utf-8") as f:
        page = f.read()
    if BEGIN not in page or END not in page:
        sys.exit("config_reference.py: %s has no %s / %s markers" % (PAGE, BEGIN, END))
    head, rest = page.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + BEGIN + "\n" + render() + END + tail
    if check:
        if new != page:
            print("config_reference.py: docs/configuration.md is out of date; run "
                  "/usr/bin/python3 scripts/config_reference.py", file=sys.stderr)
            sys.exit(1)
        return
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(PAGE), prefix=".configuration.md.")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(new)
    os.replace(tmp, PAGE)


if __name__ == "__main__":
    main()
