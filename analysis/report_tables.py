"""A batch's results as Markdown tables, from ``batch_groups.csv`` and ``batch_compare.csv``.

Pipeline position: ``DIR/batch_groups.csv, DIR/batch_compare.csv --this--> Markdown``
(``atm-dnf report DIR``). It reads those two files only and computes nothing new: every
number is a cell of them, so the tables say what the CSV files say.

* :func:`outcome_table`: one row per setting (source, model, grid keys with the resolver):
  runs and failures, then each chosen 0/1 measure as "k of n (rate %, 95 % interval)" with
  the file's interval (Wilson for 0/1 measures), and the other measures as "mean [interval]".
* :func:`comparison_table`: the paired comparisons of the chosen measures (same encounters,
  two resolvers): pairs, both means, the difference with its interval, the discordant counts
  of a 0/1 measure and the test with its p-value.
"""

from __future__ import annotations

import math

import pandas as pd

DEFAULT_MEASURES = (
    "los_dnf_any",
    "los_icao_any",
    "los_do365_any",
    "los_nmac_any",
    "reached_goal_all",
    "livelock_any",
    "min_separation_norm",
)
"""What the tables show unless told otherwise: losses of separation against each minimum
(clearance, ICAO, DO-365, NMAC), every aircraft of a run reaching its goal, a livelock, and
the closest approach in clearances."""
TITLES = {
    "los_dnf_any": "lost the clearance",
    "los_icao_any": "lost ICAO 5 NM / 1,000 ft",
    "los_do365_any": "lost DO-365 well clear",
    "los_nmac_any": "NMAC",
    "reached_goal_all": "every aircraft reached its goal",
    "livelock_any": "livelock",
    "min_separation_norm": "closest approach [clearances]",
}
"""Column titles of the measures with a name of their own (others keep their CSV name)."""


def setting_keys(group_rows: pd.DataFrame) -> list[str]:
    """The columns of ``batch_groups.csv`` that name a setting (all before ``metric``)."""
    columns = list(group_rows.columns)
    return columns[: columns.index("metric")]


def _number(value: float) -> str:
    """A mean or an interval end, to four significant digits."""
    return "n/a" if not math.isfinite(value) else f"{value:.4g}"


def _rate(row: pd.Series) -> str:
    """ "k of n (p %, lo-hi %)" of a 0/1 measure's group row."""
    n = int(row["count"])
    if n == 0:
        return "n/a"
    k = round(float(row["mean"]) * n)
    lo, hi = 100 * float(row["ci95_low"]), 100 * float(row["ci95_high"])
    return f"{k} of {n} ({100 * k / n:.1f} %, {lo:.1f}-{hi:.1f})"


def _mean(row: pd.Series) -> str:
    if int(row["count"]) == 0:
        return "n/a"
    return f"{_number(row['mean'])} [{_number(row['ci95_low'])}, {_number(row['ci95_high'])}]"


def is_rate(measure: str, group_rows: pd.DataFrame) -> bool:
    """Whether ``measure`` is a 0/1 outcome per run (``*_any``, ``*_all``) that
    ``batch_groups.csv`` gives Wilson intervals in every setting."""
    methods = group_rows.loc[group_rows["metric"] == measure, "interval_method"]
    return measure.endswith(("_any", "_all")) and bool((methods == "wilson").all())


def _text(value: object) -> str:
    """A setting's cell: empty for a missing value."""
    return "" if pd.isna(value) else str(value)


def _markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    right = ["---:" if h in ("runs", "failed", "pairs") else "---" for h in header]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(right) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def outcome_table(group_rows: pd.DataFrame, measures: tuple[str, ...]) -> list[str]:
    """Markdown lines: one row per setting, one column per measure.

    Parameters
    ----------
    group_rows : DataFrame
        ``batch_groups.csv`` as read by pandas.
    measures : tuple of str
        Metric names (``batch_groups.csv``'s ``metric`` column); those absent are left out.

    Returns
    -------
    list of str
        The table's lines (header, alignment, rows).
    """
    keys = setting_keys(group_rows)
    present = [m for m in measures if m in set(group_rows["metric"])]
    rates = {m: is_rate(m, group_rows) for m in present}
    header = [*keys, "runs", "failed", *(TITLES.get(m, m) for m in present)]
    rows = []
    for setting, rows_of_setting in group_rows.groupby(keys, sort=False, dropna=False):
        values = setting if isinstance(setting, tuple) else (setting,)
        by_metric = {str(r["metric"]): r for _, r in rows_of_setting.iterrows()}
        first = rows_of_setting.iloc[0]
        cells = [_text(v) for v in values] + [str(int(first["runs"])), str(int(first["failed"]))]
        for m in present:
            if m not in by_metric:
                cells.append("n/a")
            else:
                cells.append(_rate(by_metric[m]) if rates[m] else _mean(by_metric[m]))
        rows.append(cells)
    return _markdown(header, rows)


def comparison_table(compare_rows: pd.DataFrame, measures: tuple[str, ...]) -> list[str]:
    """Markdown lines: the paired comparisons of ``measures``, in ``batch_compare.csv``'s order.

    Parameters
    ----------
    compare_rows : DataFrame
        ``batch_compare.csv`` as read by pandas.
    measures : tuple of str
        Measure names; those absent are left out.

    Returns
    -------
    list of str
        The table's lines; only the header lines when there is nothing to compare.
    """
    header = ["measure", "setting", "a", "b", "pairs", "mean a", "mean b", "a - b [95 %]",
              "only a / only b", "test", "p"]  # fmt: skip
    rows = []
    chosen = compare_rows[compare_rows["measure"].isin(measures)]
    order = {m: k for k, m in enumerate(measures)}
    chosen = chosen.assign(_order=chosen["measure"].map(order)).sort_values("_order", kind="stable")
    for _, r in chosen.iterrows():
        binary = str(r["test"]).startswith("mcnemar")
        discordant = f"{int(r['only_a'])} / {int(r['only_b'])}" if binary else ""
        difference = (
            f"{_number(r['mean_difference'])} [{_number(r['ci95_low'])}, {_number(r['ci95_high'])}]"
        )
        p = float(r["p_value"])
        rows.append(
            [
                TITLES.get(str(r["measure"]), str(r["measure"])),
                _text(r["setting"]),
                str(r["resolver_a"]),
                str(r["resolver_b"]),
                str(int(r["n_pairs"])),
                _number(float(r["mean_a"])),
                _number(float(r["mean_b"])),
                difference,
                discordant,
                str(r["test"]),
                "n/a" if not math.isfinite(p) else f"{p:.2g}",
            ]
        )
    return _markdown(header, rows)
