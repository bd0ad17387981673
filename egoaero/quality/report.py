"""The human-readable quality report: images (RGB uint8 arrays) the stage writes as PNGs next to quality.json --
per-finger contact gaps over time (before/after the bounded projection, and after contact_opt when present), the
per-finger corrections ||Delta H_t^f|| against delta_max, and a summary page. Rendered with matplotlib's Agg canvas
(no global pyplot state)."""

from __future__ import annotations

import numpy as np

from egoaero.hand.skeleton import FINGERS
from egoaero.quality.config import QualityConfig
from egoaero.quality.score import ContactState, QualityAssessment

_STATE_COLOURS = {ContactState.OUTSIDE: "#ffffff", ContactState.INVALID: "#bbbbbb", ContactState.FREE: "#e8e8e8",
                  ContactState.CONTACT: "#2ca02c", ContactState.REPAIRED: "#ffbf00",
                  ContactState.UNRECOVERABLE: "#d62728"}


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _to_image(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _shade_window(ax, a: QualityAssessment) -> None:
    t = np.arange(len(a.window))
    ax.fill_between(t, 0, 1, where=a.window, color="#dde8f5", transform=ax.get_xaxis_transform(), lw=0)


def gaps_figure(a: QualityAssessment, cfg: QualityConfig) -> np.ndarray:
    """(H,W,3) uint8: per-finger pad gaps (mm) over time."""
    fig = _figure(10, 11)
    axes = fig.subplots(5, 1, sharex=True)
    t = np.arange(len(a.window))
    for f, ax in enumerate(axes):
        _shade_window(ax, a)
        ax.plot(t, a.gaps_before[:, f] * 1000, color="#7f7f7f", lw=1.2, label="before (reconstructed)")
        ax.plot(t, a.gaps_after[:, f] * 1000, color="#1f77b4", lw=1.5, label="after bounded projection")
        if a.gaps_reference is not None:
            ax.plot(t, a.gaps_reference[:, f] * 1000, color="#9467bd", lw=1.0, ls="--", label="after contact_opt")
        ax.axhline(cfg.recoverability.eps_gap * 1000, color="#2ca02c", lw=0.8, ls=":", label="eps_g")
        ax.axhline(0.0, color="black", lw=0.5)
        q = a.q_rec[f]
        ax.set_ylabel(f"{FINGERS[f]}\n(mm)")
        ax.set_title(f"{FINGERS[f]}: {'candidate' if a.candidates[f] else 'not a candidate'}"
                     + (f", Q_rec = {q:.2f}" if np.isfinite(q) else ""), fontsize=9, loc="left")
        finite = np.concatenate([x[np.isfinite(x)] for x in (a.gaps_before[:, f], a.gaps_after[:, f])] + [[0.0]])
        ax.set_ylim(max(-20.0, finite.min() * 1000 - 2), min(60.0, finite.max() * 1000 + 2))
    axes[0].legend(fontsize=7, loc="upper right", ncol=4)
    axes[-1].set_xlabel("frame (shaded: active window W)")
    fig.suptitle(f"Contact gaps per finger (the fingertip pad's contact points) -- decision: {a.decision}, Q = {a.score:.3f}")
    fig.tight_layout()
    return _to_image(fig)


def corrections_figure(a: QualityAssessment, cfg: QualityConfig) -> np.ndarray:
    """(H,W,3) uint8: ||Delta H_t^f|| per finger over time, with delta_max and eps_Delta, and the contact states."""
    fig = _figure(10, 7)
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    t = np.arange(len(a.window))
    _shade_window(ax, a)
    norms = a.projection.norms * 1000
    for f in range(5):
        ax.plot(t, norms[:, f], lw=1.2, label=FINGERS[f])
    ax.axhline(cfg.projection.delta_max * 1000, color="#d62728", ls="--", lw=0.8, label="delta_max")
    ax.axhline(cfg.recoverability.eps_delta * 1000, color="#ff7f0e", ls=":", lw=0.8, label="eps_Delta")
    ax.set_ylabel("correction ||Delta H|| (mm)")
    ax.legend(fontsize=7, ncol=7, loc="upper right")
    ax.set_title(f"Bounded corrections: B_repair = {a.terms['B_repair']:.3f}", fontsize=10, loc="left")
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([_STATE_COLOURS[s] for s in ContactState])
    ax2.imshow(a.state.T, aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(ContactState) - 0.5, interpolation="nearest")
    ax2.set_yticks(range(5), FINGERS)
    rows = [("object tracking failure", a.track_failure), ("implausible articulation", a.articulation_failure),
            ("motion without contact", a.motion_without_contact)]
    for k, (name, mask) in enumerate(rows):
        on = np.flatnonzero(mask)
        ax2.scatter(on, np.full(len(on), 5.0 + 0.5 * k), s=6, marker="s", color=["#8c564b", "#e377c2", "#17becf"][k],
                    label=name)
    ax2.set_ylim(6.5, -0.5)
    ax2.legend(fontsize=6, loc="lower right", ncol=3)
    ax2.set_xlabel("frame   (states: green contact, amber repaired, red unrecoverable, grey invalid/free)")
    fig.tight_layout()
    return _to_image(fig)


def summary_figure(a: QualityAssessment, cfg: QualityConfig) -> np.ndarray:
    """(H,W,3) uint8: the decision, Q and its terms, per-finger table and failure attribution."""
    fig = _figure(9, 7)
    ax_text, ax_bar = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1]})
    ax_text.axis("off")
    colour = {"accept": "#2ca02c", "repairable": "#ff7f0e", "recapture": "#d62728"}[a.decision]
    s = a.summary()
    lines = [f"Q = exp(-{cfg.score.alpha:g} R - {cfg.score.beta:g} B - {cfg.score.gamma:g} U) = {a.score:.3f}",
             f"accept >= {cfg.score.accept_score:g}, repairable >= {cfg.score.repair_score:g}", "",
             f"R_after = {a.terms['R_after']:.3f} (gap {a.terms['r_gap']:.3f}, penetration {a.terms['r_pen']:.3f})",
             f"B_repair = {a.terms['B_repair']:.3f}",
             f"U_unresolved = {a.terms['U_unresolved']:.3f} (tracking {a.terms['u_track']:.3f}, articulation "
             f"{a.terms['u_articulation']:.3f}, motion w/o contact {a.terms['u_motion']:.3f})", "",
             f"window W: {s['window']['frames']} frames ({s['window']['first']}-{s['window']['last']}), "
             f"object motion {s['window']['object_motion_frames']}",
             f"opposing finger: {s['opposing_finger']}", "",
             "finger   cand  Q_rec  gap before/after (mm)  corr (mm)"]
    for name, pf in s["per_finger"].items():
        def n(x):
            return "  -  " if x is None else f"{x:5.1f}"
        q = "  -  " if pf["q_rec"] is None else f"{pf['q_rec']:.2f} "
        lines.append(f"{name:<8} {'yes' if pf['candidate'] else 'no ':<5} {q}  {n(pf['gap_before_mm_median'])} /"
                     f" {n(pf['gap_after_mm_median'])}        {n(pf['correction_mm_median'])}")
    lines += ["", "failure attribution: " + (", ".join(a.attribution) if a.attribution else "none")]
    lines += [f"note: {x}" for x in a.notes]
    ax_text.text(0.0, 1.0, f"decision: {a.decision.upper()}", color=colour, fontsize=18, weight="bold",
                 va="top", transform=ax_text.transAxes)
    ax_text.text(0.0, 0.9, "\n".join(lines), fontsize=8, family="monospace", va="top", transform=ax_text.transAxes)
    names = list(a.contributions)
    ax_bar.barh(range(len(names)), [a.contributions[k] for k in names], color="#1f77b4")
    ax_bar.set_yticks(range(len(names)), [k.replace("_", " ") for k in names], fontsize=7)
    ax_bar.axvline(-np.log(max(cfg.score.accept_score, 1e-12)), color="#2ca02c", ls="--", lw=0.8, label="accept")
    ax_bar.axvline(-np.log(max(cfg.score.repair_score, 1e-12)), color="#d62728", ls="--", lw=0.8, label="recapture")
    ax_bar.invert_yaxis()
    ax_bar.set_xlabel("share of -log Q")
    ax_bar.legend(fontsize=7)
    fig.tight_layout()
    return _to_image(fig)
