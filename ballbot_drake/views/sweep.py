"""The figure of a sweep: each metric against the swept value."""

import math

from ballbot_drake.views.plotting import pyplot

#: (row key, axis label, factor) of each panel.
PANELS = (("goal_error_m", "goal error [mm]", 1e3),
          ("final_speed_m_per_s", "final speed [m/s]", 1.0),
          ("settle_rms_error_m", "RMS distance after the plan [mm]", 1e3),
          ("settled_at_s", "settled at [s] (gap: never settled)", 1.0),
          ("peak_lean_deg", "peak lean [deg]", 1.0),
          ("peak_torque_Nm", "peak torque [N m]", 1.0))


def plot_sweep(rows, names, title):
    """One figure of analysis.sweep's ``rows``, a panel per metric
    (PANELS) against the first of the swept ``names``, one line per
    value of the others: a reached goal a dot, a missed one an open
    circle, a fall a cross; a row that did not run (unstable gains, a
    failure) a grey band; a run that never settled has no point in the
    settled-at panel (the lines break where a row has no value)."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(10, 9), sharex=True)
    name, others = names[0], list(names[1:])
    groups = sorted({tuple(row[k] for k in others) for row in rows})
    for group in groups:
        members = [row for row in rows
                   if tuple(row[k] for k in others) == group]
        label = ", ".join(f"{k} = {v:g}" for k, v in zip(others, group))
        for ax, (key, ylabel, factor) in zip(axes.flat, PANELS):
            ran = [row for row in members if row[key] is not None]
            line, = ax.plot(  # broken where a row has no value
                [row[name] for row in members],
                [math.nan if row[key] is None else factor * row[key]
                 for row in members], "-", lw=1, label=label or None)
            for row in ran:
                ax.plot(row[name], factor * row[key],
                        "x" if row["fell"] else "o",
                        color=line.get_color(), fillstyle="full"
                        if row["reached_goal"] else "none")
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            for row in members:
                if row["goal_error_m"] is None:
                    ax.axvline(row[name], color="0.6", lw=5, alpha=0.4,
                               label="not run (unstable gains or "
                               "failed)")
    for ax in axes[-1]:
        ax.set_xlabel(name)
    handles = dict(zip(*reversed(axes[0, 0].get_legend_handles_labels())))
    if handles:
        axes[0, 0].legend(handles.values(), handles.keys(), fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
