"""`python -m cmsweep classify`: the order of one trace (measures.table.judge) as text or JSON."""

import json
import math


def as_json(result):
    """One JSON object; JSON has no NaN, so an undefined value is null."""
    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list):
            return [plain(x) for x in v]
        return None if isinstance(v, float) and math.isnan(v) else v
    return json.dumps(plain(result))


def as_text(result):
    """A summary line, then one line per rhythmic stretch."""
    onset = "" if math.isnan(result["onset_s"]) else f", order from {result['onset_s']:.1f} s"
    period = "" if math.isnan(result["period_steps"]) else f", period {result['period_steps']:.2f} chaos steps"
    lines = [f"class {result['class']}{' (still)' if result['still'] else ''}{onset}{period}; "
             f"{result['n_patterns']} pattern(s), {result['switches']} switch(es)"]
    for p in result["patterns"]:
        shape = f"axis {p['axis_deg']:.0f} deg" if p["rotation"] == 0 else ("anticlockwise" if p["rotation"] > 0 else "clockwise")
        lines.append(f"  {p['start_s']:7.1f}-{p['end_s']:7.1f} s  period {p['period_steps']:6.2f}  {shape}  "
                     f"amplitude {p['amplitude']:.3g} m")
    return "\n".join(lines)
