#!/usr/bin/env python3
"""Prints the median of every criterion benchmark under target/criterion as a Markdown table.
Run after `cargo bench ...`: python3 tools/bench-report.py"""
import json
import pathlib

root = pathlib.Path(__file__).resolve().parent.parent / "target" / "criterion"
rows = []
for est in sorted(root.glob("**/new/estimates.json")):
    name = " / ".join(est.relative_to(root).parts[:-2])
    d = json.loads(est.read_text())
    med = d["median"]["point_estimate"]
    lo, hi = d["median"]["confidence_interval"]["lower_bound"], d["median"]["confidence_interval"]["upper_bound"]
    unit, scale = ("µs", 1e3) if med >= 1e3 else ("ns", 1.0)
    rows.append(f"| {name} | {med / scale:.2f} {unit} | [{lo / scale:.2f}, {hi / scale:.2f}] |")
print("| benchmark | median | 95% CI of the median |\n|---|---|---|")
print("\n".join(rows))
