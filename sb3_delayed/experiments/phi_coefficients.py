"""Paper Figure 2: the normalised weights ``y(t) = Phi_D(t) / sum_i Phi_D(i)`` for D = 0..9.

The mode of the distribution moves right as D grows: a delayed criterion puts its weight on later
rewards. Discounts are the maze experiments' ``gamma_i = 0.99 - i/1000`` (``--equal`` for all
``gamma_i = 0.99``, the negative binomial case).

    python -m sb3_delayed.experiments.phi_coefficients --max-delay 9 --horizon 2000
"""

from __future__ import annotations

import csv

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.experiments.common import Recorder, output_parser, paper_discount


def phi_table(max_delay: int, horizon: int, equal: bool = False, gamma_0: float = 0.99) -> np.ndarray:
    """(max_delay+1, horizon) array whose row D is ``Phi_D(t) / sum_t Phi_D(t)`` (exact infinite mass)."""
    if equal:
        discount = DelayedDiscount(np.full(max_delay + 1, gamma_0))
    else:
        discount = paper_discount(max_delay, gamma_0)
    # Phi_d of the largest criterion holds every smaller delay d as row d
    return discount.phi(horizon) / discount.level_masses()[:, None]


def main(argv: list[str] | None = None) -> None:
    parser = output_parser(__doc__.splitlines()[0])
    parser.add_argument("--max-delay", type=int, default=9, help="largest delay D (default 9)")
    parser.add_argument("--horizon", type=int, default=2000, help="time steps drawn (default 2000)")
    parser.add_argument("--gamma", type=float, default=0.99, help="gamma_0 (default 0.99)")
    parser.add_argument(
        "--equal", action="store_true", help="all gamma_i = gamma_0 instead of gamma_0 - i/1000"
    )
    args = parser.parse_args(argv)
    recorder = Recorder("phi_coefficients", args.out, argv)

    table = phi_table(args.max_delay, args.horizon, args.equal, args.gamma)
    with open(args.out / "phi_coefficients.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", *[f"D{d}" for d in range(args.max_delay + 1)]])
        for t in range(args.horizon):
            writer.writerow([t, *[f"{value:.6e}" for value in table[:, t]]])

    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(6.4, 3.8))
    colors = plt.cm.viridis(np.linspace(0.0, 0.95, args.max_delay + 1))
    for delay in range(args.max_delay + 1):
        ax.plot(np.arange(args.horizon), table[delay], color=colors[delay], label=f"D = {delay}")
        mode = int(np.argmax(table[delay]))
        ax.plot([mode], [table[delay, mode]], "o", color=colors[delay], markersize=3)
    gammas = "all 0.99" if args.equal else r"$\gamma_i = 0.99 - i/1000$"
    ax.set(
        xlabel="t",
        ylabel=r"$\Phi_D(t) / \sum_i \Phi_D(i)$",
        title=f"Normalised delayed discounts ({gammas}); dots: modes",
    )
    ax.set_ylim(0.0, min(1.05 * table[:, 1:].max(), 1.0))
    ax.legend(ncol=2, fontsize=7)
    figure.tight_layout()
    figure.savefig(args.out / "phi_coefficients.png", dpi=130)
    plt.close(figure)
    modes = ", ".join(f"D={d}: {int(np.argmax(table[d]))}" for d in range(args.max_delay + 1))
    recorder.finish(f"modes of Phi_D: {modes}")


if __name__ == "__main__":
    main()
