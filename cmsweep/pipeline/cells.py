"""Per-cell aggregation of a sweep's instances (cells.parquet) and the statistic Fig. 7 quotes."""

import numpy as np

from cmsweep.config.spec import GRID_KEYS

CLASS_SCORE = {"A": 2, "B": 1, "C": 0}      # order classes, most ordered first


def parameter_columns(table):
    """A sweep's parameter columns in a table of instances or cells: the grid keys it holds, then
    the swept body quantities (body.NAME)."""
    return [k for k in GRID_KEYS if k in table] + sorted(c for c in table.columns if c.startswith("body."))


def cell_table(instances):
    """One row per parameter cell: counts, probabilities, the class distribution and means."""
    keys = ["cell"] + parameter_columns(instances)      # a cell's axes
    # P(true exponent <= delta) over the instances that have one: NaN, not 0, under --no-tangent
    true_known = instances["true_ordered"].where(np.isfinite(instances["lyap_true"])).astype(float)
    g = instances.assign(_true_known=true_known).groupby(keys, sort=True)
    cells = g.agg(n=("ic", "size"), n_diverged=("diverged", "sum"),
                  p_ordered=("ordered", "mean"), p_true_ordered=("_true_known", "mean"),
                  mean_lyap_max=("lyap_max", "mean"), mean_lyap_true=("lyap_true", "mean"),
                  p_singular=("lyap_singular", "mean"), mean_rhythmicity=("rhythmicity", "mean"),
                  p_still=("still", "mean"),
                  mean_clusters=("n_clusters", "mean")).reset_index()
    if "n_switches" in instances:         # the patterns of Table 2's rule (measures.order)
        pat = g.agg(mean_switches=("n_switches", "mean"), mean_period_steps=("period_steps", "mean"),
                    mean_dwell_s=("mean_dwell_s", "mean"))
        cells = cells.merge(pat.reset_index(), on=keys)
    classes = list(CLASS_SCORE)
    for c in classes:
        cells[f"frac_{c}"] = g["order_class"].apply(lambda s, c=c: float((s == c).mean())).to_numpy()
    frac = cells[[f"frac_{c}" for c in classes]].to_numpy()
    cells["majority_class"] = np.array(classes)[np.argmax(frac, axis=1)]   # ties: the more ordered
    cells["class_score"] = frac @ np.array([float(CLASS_SCORE[c]) for c in classes])
    if "speed" in instances:              # mobile bodies (locomotion.py): the insect's map
        loc = g.agg(mean_speed=("speed", "mean"), mean_heading_stability=("heading_stability", "mean"),
                    p_steady=("locomotion_onset_s", lambda s: float(np.isfinite(s).mean())))
        cells = cells.merge(loc.reset_index(), on=keys)
    if "goal_reached_s" in instances:
        reach = g.agg(p_reached=("goal_reached_s", lambda s: float(np.isfinite(s).mean())))
        cells = cells.merge(reach.reset_index(), on=keys)
    return cells


def rank_correlation(cells, column="p_ordered"):
    """Spearman rank correlation over cells between `column` (p_ordered: the paper's measure;
    p_true_ordered: the whole system's exponent) and the mean class score."""
    if len(cells) < 3:
        return float("nan")
    r = cells[[column, "class_score"]].rank().corr().iloc[0, 1]
    return float(r)
