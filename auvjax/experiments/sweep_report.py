"""A sweep's report: trials.csv (every trial), best.json (the best five) and the figures (`sweep.py`).

Written from the Optuna study alone, so any worker, or a later `sweep.py` of the same command,
writes the same files; each file atomically (`results`), so workers writing at once never leave a
half-written one.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

from auvjax.experiments.storage import quiet_experimental
from auvjax.files import results


def write_report(study, out_dir: str) -> dict[str, Any]:
    """trials.csv (every trial), best.json (the best five), and Optuna's figures, written atomically."""
    from optuna.trial import TrialState

    rows = []
    for t in study.get_trials(deepcopy=False):
        rows.append({"number": t.number, "state": t.state.name, "value": "" if t.value is None else t.value,
                     **{f"param {k}": v for k, v in t.params.items()},
                     **{k: json.dumps(v) if isinstance(v, list) else v for k, v in t.user_attrs.items()}})
    fields = sorted({k for row in rows for k in row}, key=lambda k: (k not in ("number", "state", "value"), k))
    results.write_csv_atomic(os.path.join(out_dir, "trials.csv"), [{k: r.get(k, "") for k in fields} for r in rows])
    complete = sorted((t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE),
                      key=lambda t: -float(t.value if t.value is not None else -math.inf))
    best = [{"number": t.number, "value": t.value, "params": t.params, **t.user_attrs} for t in complete[:5]]
    counts = {state.name: sum(t.state == state for t in study.get_trials(deepcopy=False)) for state in TrialState}
    report = {"study": study.study_name, "counts": counts, "best": best, "figures": write_figures(study, out_dir)}
    results.write_json_atomic(os.path.join(out_dir, "best.json"), report)
    return report


def write_figures(study, out_dir: str) -> dict[str, str]:
    """Optimisation history, parameter importances and success against energy; a figure that cannot be
    drawn yet (too few complete trials) is named with the reason instead."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.visualization import matplotlib as optuna_plots

    folder = os.path.join(out_dir, "figures")
    os.makedirs(folder, exist_ok=True)
    figures: dict[str, str] = {}
    for name, draw in (("optimization_history", optuna_plots.plot_optimization_history),
                       ("param_importances", optuna_plots.plot_param_importances),
                       ("success_vs_energy", _success_vs_energy)):
        path = os.path.join(folder, f"{name}.png")
        try:
            with quiet_experimental():
                axes: Any = draw(study)
            figure: Any = axes.figure if hasattr(axes, "figure") else axes.flat[0].figure
            # A temporary file of its own (results.atomic_write): workers sharing a study write
            # the same figures at once, and a shared temporary name lets one rename the other's.
            with results.atomic_write(path, binary=True) as f:
                figure.savefig(f, format="png", dpi=110, bbox_inches="tight")
            figures[name] = os.path.relpath(path, out_dir)
        except (ValueError, RuntimeError, ZeroDivisionError) as error:
            figures[name] = f"not drawn: {error}"
    return figures


def _success_vs_energy(study):
    """Each complete trial's mean best-model validation success against its sum ||u|| / the PID's."""
    from matplotlib.figure import Figure
    from optuna.trial import TrialState

    trials = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    if not trials:
        raise ValueError("no complete trial yet")
    fig = Figure(figsize=(6, 4.5))
    ax = fig.subplots()
    x = [t.user_attrs["mean_sum_u"] / t.user_attrs["pid_mean_sum_u"] for t in trials]
    y = [t.user_attrs["success"] for t in trials]
    ax.scatter(x, y)
    for t, xi, yi in zip(trials, x, y, strict=True):
        ax.annotate(str(t.number), (xi, yi), fontsize=8)
    ax.axvline(1.0, color="k", linestyle="--", linewidth=1, label="PID energy")
    ax.set_xlabel("mean sum ||u|| / PID's (best models)")
    ax.set_ylabel("validation success (%)")
    ax.set_title("Trials: success against energy")
    ax.legend(fontsize=8)
    return ax
