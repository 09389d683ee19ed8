"""The figures' common parts: a matplotlib figure off screen, its atomic save, and an x-y plot of
sweep rows against one swept parameter."""

import os


def num(v):
    """A row's value as a float (None and "" as NaN)."""
    return float("nan") if v is None or v == "" else float(v)


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, plt, path):
    """Write the figure to ``path`` whole or not at all."""
    fig.tight_layout()
    tmp = path + ".part.png"
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


def xy_plot(path, rows, swept, series, ylabel, title):
    """``series`` [(row key, marker, label)] against the swept parameter; False if it is not a number."""
    plt = pyplot()
    xs = [r[swept] for r in rows]
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
        return False
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for key, marker, label in series:
        ax.plot(xs, [num(r.get(key)) for r in rows], marker, label=label)
    ax.set_xlabel(swept)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, plt, path)
    return True
