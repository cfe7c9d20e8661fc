#!/usr/bin/env python3
"""The core's public surface, from rustdoc's pages of a `--no-default-features` build.

Prints the items of rustdoc's all-items list, the inherent methods and the public fields of
each, and their totals; exits 1 when the list has more than LIMIT entries (issue 30: a host
meets the facade of src/lib.rs, not the crate's internals). Usage:
    cargo doc --no-deps --no-default-features --lib && python3 .ci/core-surface.py
"""
import os, re, sys

LIMIT = 80
doc = os.path.join(os.path.dirname(__file__), "..", "target", "doc", "deferred_phong")
text = open(os.path.join(doc, "all.html")).read()
items = re.findall(r'<li><a href="([^"]+)">', text)
methods = fields = 0
rows = []
for page in items:
    html = open(os.path.join(doc, page)).read()
    inherent = html.split('id="trait-implementations"')[0]
    inherent = inherent.split('id="implementations"')[1] if 'id="implementations"' in inherent else ""
    m = len(set(re.findall(r'id="method\.([a-z0-9_]+)"', inherent)))
    f = len(set(re.findall(r'id="structfield\.([a-z0-9_]+)"', html)))
    methods += m
    fields += f
    rows.append((page, m, f))
for page, m, f in rows:
    print(f"{page:45} {m:3} methods {f:3} fields")
print(f"{len(items)} items (limit {LIMIT}), {methods} inherent methods, {fields} public fields")
sys.exit(1 if len(items) > LIMIT else 0)
