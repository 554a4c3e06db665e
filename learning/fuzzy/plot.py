"""Fig. 14 analogue: the membership functions of one rule and the Larsen inference of one sample."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from learning.classes import motion_of
from learning.errors import InvalidInputError
from learning.fuzzy.ratios import RATIO_NAMES, as_features, wrench_ratios
from learning.fuzzy.rules import INPUT_UNIVERSE, OUTPUT_NAMES, OUTPUT_TERMS, OUTPUT_UNIVERSE, FuzzyRuleBase, rule_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes

_TERM_NAMES = {-1: "−", 0: "0", 1: "+"}


def plot_membership_functions(
    rule_base: FuzzyRuleBase, path: str | os.PathLike[str], *, label: int = 7, sample: npt.ArrayLike | None = None
) -> Path:
    """Write a PNG: top row, rule ``label``'s input MFs (other rules faint) with the sample's ratios and
    grades; bottom row, the output term MFs, rule ``label``'s Larsen-scaled consequent w·μ, the max
    aggregate of all rules and its centroid.

    ``sample`` is one feature row (5,) [N, N·m]; by default the rule's centre moved by ±0.6 spreads per
    ratio (so the grades are below 1 and the Larsen scaling is visible). Firing strengths are drawn
    absolute (product of the grades); the centroid does not depend on their common scale. Returns the path.
    Raises :class:`InvalidInputError` for a bad ``label`` or a ``sample`` that is not one feature row.
    """
    # Imported here so that the inference core does not load matplotlib.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = rule_label(label)
    ratios = _sample_ratios(rule_base, k, sample)
    fig, axes = plt.subplots(2, 5, figsize=(16, 6.5), constrained_layout=True)
    _plot_inputs(axes[0], rule_base, k, ratios)
    _plot_outputs(axes[1], rule_base, k, ratios)
    fig.suptitle(f"Fuzzy rule {k} (Fig. 14 analogue)")
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, dpi=100, format="png")
        os.replace(tmp, out)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return out


def _sample_ratios(rule_base: FuzzyRuleBase, k: int, sample: npt.ArrayLike | None) -> npt.NDArray[np.float64]:
    """Ratio row (1, 5) of ``sample``, or of rule k's centre moved by ±0.6 spreads when it is None."""
    if sample is None:
        moved = rule_base.centers[k - 1] + 0.6 * rule_base.spreads[k - 1] * np.array([1, -1, 1, -1, 1])
        default: npt.NDArray[np.float64] = (moved / max(np.linalg.norm(moved), 1e-12))[None, :]
        return default
    ratios = wrench_ratios(as_features(sample, field="sample"), length_m=rule_base.length_m)
    if ratios.shape[0] != 1:
        raise InvalidInputError("sample", f"has {ratios.shape[0]} rows", allowed="one feature row (5,)")
    return ratios


def _plot_inputs(row: Sequence[Axes], rule_base: FuzzyRuleBase, k: int, ratios: npt.NDArray[np.float64]) -> None:
    """Top row: rule k's antecedent MFs over the other rules' (faint), the sample's ratio and grade."""
    own = rule_base.input_mfs(k)
    others = [rule_base.input_mfs(j) for j in range(1, 19) if j != k]
    for i, ax in enumerate(row):
        for other in others:
            ax.plot(INPUT_UNIVERSE, other[i], color="0.85", lw=0.7)
        ax.plot(INPUT_UNIVERSE, own[i], color="C0", lw=2, label=f"rule {k}")
        value = ratios[0, i]
        grade = np.interp(value, INPUT_UNIVERSE, own[i])
        ax.axvline(value, color="C3", lw=1)
        ax.plot([value], [grade], "o", color="C3")
        ax.set_title(f"{RATIO_NAMES[i]} = {value:+.2f}  (μ = {grade:.2f})", fontsize=9)
        ax.set_xlim(-1, 1)
        ax.set_ylim(0, 1.05)
    row[0].set_ylabel("membership")
    row[0].legend(loc="upper left", fontsize=8)


def _plot_outputs(row: Sequence[Axes], rule_base: FuzzyRuleBase, k: int, ratios: npt.NDArray[np.float64]) -> None:
    """Bottom row: output term MFs, rule k's Larsen consequent, the max aggregate and its centroid; a legend."""
    result = rule_base.infer_ratios(ratios)
    firing = np.exp(rule_base.log_firing_strengths(ratios))
    weight = firing[0, k - 1]
    motion = motion_of(k)
    terms = rule_base.output_mfs()
    for j, (ax, name) in enumerate(zip(row, OUTPUT_NAMES, strict=False)):
        for t, sign in enumerate(OUTPUT_TERMS[name]):
            ax.plot(OUTPUT_UNIVERSE, terms[name][t], "--", color="0.5", lw=1)
            ax.text(sign, 1.02, _TERM_NAMES[sign], ha="center", fontsize=9)
        consequent = weight * terms[name][OUTPUT_TERMS[name].index(motion[j])]
        ax.fill_between(OUTPUT_UNIVERSE, consequent, color="C0", alpha=0.35, label=f"w·μ (rule {k})")
        ax.plot(OUTPUT_UNIVERSE, rule_base.aggregate(firing, name)[0], color="k", lw=1.5, label="max aggregate")
        ax.axvline(result.outputs[0, j], color="C3", lw=1.5, label=f"centroid {result.outputs[0, j]:+.2f}")
        ax.set_title(f"output {name}", fontsize=9)
        ax.set_xlim(OUTPUT_UNIVERSE[0], OUTPUT_UNIVERSE[-1])
        ax.set_ylim(0, 1.1)
        ax.legend(loc="upper left", fontsize=7)
    row[0].set_ylabel("membership")
    for ax in row[len(OUTPUT_NAMES) :]:
        ax.axis("off")
    row[3].text(
        0.0,
        0.8,
        f"rule {k}: {motion.describe()}\n"
        f"firing strength w = {weight:.3f} (product of the grades)\n"
        f"inferred class {int(result.classes[0])}: {motion_of(int(result.classes[0])).describe()}\n"
        "Larsen: AND = product, implication = product,\naggregation = max, centroid",
        transform=row[3].transAxes,
        va="top",
        fontsize=9,
    )
