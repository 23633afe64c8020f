"""What a fit hands back: the fitted vehicle file, its table and a figure (docs/identification.md §4)."""

from __future__ import annotations

import copy
import datetime
import hashlib
import os

import numpy as np

from auvjax.identification.fit import FitResult
from auvjax.identification.log import ATTITUDE, POSITION, VELOCITY

CHANNEL_NAMES = VELOCITY + ATTITUDE + POSITION
CHANNEL_UNITS = ("m/s",) * 3 + ("rad/s",) * 3 + ("rad",) * 3 + ("m",) * 3


def file_digest(path: str) -> str:
    with open(path, "rb") as handle:
        return hashlib.sha256(handle.read()).hexdigest()


def kept_groups(result: FitResult) -> list[str]:
    """The fitted groups whose every parameter the log excites (the others keep the file's values)."""
    p = result.parametrisation
    return [group for group in p.groups if group != "current" and bool(np.all(result.is_excited[p.slices[group]]))]


def fitted_vehicle(data: dict, result: FitResult, log_path: str, today: datetime.date | None = None) -> dict:
    """A copy of vehicle file `data` with the groups the log excites replaced by the fit, each citing the
    log (its name and SHA-256) and the date, with its previous value and source, its standard deviation."""
    out = copy.deepcopy(data)
    day = (today or datetime.date.today()).isoformat()
    where = f"{os.path.basename(log_path)} (sha256 {file_digest(log_path)[:16]})"
    p = result.parametrisation
    kept = kept_groups(result)
    fields = p.file_fields(result.theta, data, tuple(kept))
    for field, new in fields.items():
        groups = [group for group in kept if field in p.fields_of(group)]
        entry = out
        for key in field.split("."):  # an actuator model's coefficient: GROUP.KEY
            entry = entry[key]
        previous = {"value": entry["value"], "source": entry.get("source", "")}
        if isinstance(new, dict):  # the rotor's value and reverse_value
            previous.update({key: entry[key] for key in new if key in entry})
            entry.update(new)
        else:
            entry["value"] = new
        entry["source"] = (f"identified by auvjax identify.py from the dive log {where} on {day}"
                           + (" (about the fitted centre of gravity)" if "center_of_gravity" in groups else ""))
        entry["identification"] = {"previous": previous,
                                   "std": [float(v) for group in groups for v in result.std[p.slices[group]]],
                                   "std_of": [q.label for group in groups for q in p.parameters[p.slices[group]]]}
    out["_about"] = (f"{data.get('_about', '')} Fitted to the dive log {where} on {day}: "
                     f"{', '.join(kept) if kept else 'nothing (the log excites none of the groups asked for)'}.")
    return out


def parameter_table(result: FitResult) -> str:
    """One line per parameter: file value, fitted value, standard deviation, and whether the log excites it."""
    width = max([28] + [len(parameter.label) for parameter in result.parametrisation.parameters])
    lines = [f"{'parameter':{width}s} {'file':>11s} {'fitted':>11s} {'std':>10s}  excited"]
    for parameter, value, std, excited in zip(result.parametrisation.parameters, result.values, result.std,
                                              result.is_excited, strict=True):
        lines.append(f"{parameter.label:{width}s} {parameter.file_value:11.5g} {value:11.5g} {std:10.3g}  "
                     f"{'yes' if excited else 'NO: kept at the file value'}")
    return "\n".join(lines)


def error_table(result: FitResult) -> str:
    """The held-out windows' RMS prediction error per channel, the file's model against the fitted one."""
    lines = [f"{'channel':8s} {'unit':6s} {'file model':>11s} {'fitted':>11s}"]
    for name, unit, before, after in zip(CHANNEL_NAMES, CHANNEL_UNITS, result.rmse_before, result.rmse_after,
                                         strict=False):
        lines.append(f"{name:8s} {unit:6s} {before:11.4g} {after:11.4g}")
    return "\n".join(lines)


def plot_fit(result: FitResult, path: str, windows: int = 8) -> None:
    """The logged against the simulated body velocities on the first held-out windows (file model and fit)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    held = result.held_out
    count = min(windows, held.time.shape[0])
    figure, axes = plt.subplots(6, 1, figsize=(10, 11), sharex=True)
    for channel, axis in enumerate(axes):
        for k in range(count):
            t = held.time[k]
            label = k == 0
            axis.plot(t, held.measured[k, :, channel], ".", color="0.5", ms=3, label="logged" if label else None)
            axis.plot(t, result.predicted_before[k, :, channel], "--", color="tab:red", lw=1,
                      label="vehicle file" if label else None)
            axis.plot(t, result.predicted_after[k, :, channel], "-", color="tab:blue", lw=1.2,
                      label="fitted" if label else None)
        axis.set_ylabel(f"{CHANNEL_NAMES[channel]} [{CHANNEL_UNITS[channel]}]")
        axis.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncol=3, fontsize=8)
    axes[0].set_title("held-out windows: each simulated from its start under the logged commands")
    axes[-1].set_xlabel("time [s]")
    figure.tight_layout()
    temporary = f"{path}.tmp.png"
    figure.savefig(temporary, dpi=110)
    plt.close(figure)
    os.replace(temporary, path)
