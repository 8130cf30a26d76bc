"""A design under an objective, as a row of numbers and as a printed table:
the report of the main job (`optimise/tune_gyro.py`)."""

import math

import equinox as eqx
import jax.numpy as jnp

from ..carrier import Earth, default_earth
from ..gyro import GyroPendulum, modes
from ._base import AbstractObjective

# rad per arc-second.
_ARCSEC = math.pi / (180 * 3600)
# J and its terms from one computation (for a TimeObjective, one compile).
_evaluate = eqx.filter_jit(lambda objective, design: objective.evaluate(design))


def design_summary(
    name: str,
    design: GyroPendulum,
    objective: AbstractObjective,
    earth: Earth | None = None,
) -> dict:
    """A design's parameters, periods and objective, JSON-able.

    **Arguments:**

    - `name`: the design's label.
    - `design`: a `GyroPendulum`.
    - `objective`: an `AbstractObjective`; its terms (`evaluate`) give the
        per-band (or per-scenario) columns.
    - `earth`: the Earth of the periods (default `Earth()`).

    **Returns:** dict with `design` (the name), `z_M_m` [m], `H0_kgm2_s`
    [kg m^2/s], `period_nutation_s` [s], `period_precession_min` [min],
    `rms_by_band_arcsec` (the root of each term) and `rms_total_arcsec`
    ($\\sqrt{J}$) [arcsec].
    """
    md = modes(design, default_earth(earth))
    J, terms = _evaluate(objective, design)
    bands = {k: float(jnp.sqrt(v)) for k, v in terms.items()}
    return {
        "design": name,
        "z_M_m": float(design.z_M),
        "H0_kgm2_s": float(design.H0),
        "period_nutation_s": float(md.period_nutation),
        "period_precession_min": float(md.period_precession) / 60,
        "rms_by_band_arcsec": {k: v / _ARCSEC for k, v in bands.items()},
        "rms_total_arcsec": float(jnp.sqrt(J)) / _ARCSEC,
    }


def summary_table(rows: list[dict]) -> str:
    """The rows of `design_summary` as a fixed-width table (z_M in um, periods
    in ms and min, deviations in arcsec), one column per term of the first
    row, with a header, a rule and a footnote."""
    bands = list(rows[0]["rms_by_band_arcsec"])
    head = (
        f"{'design':<22}{'z_M [um]':>12}{'H0 [kg m2/s]':>14}{'T_nut [ms]':>11}"
        f"{'T_prec [min]':>13}"
        + "".join(f"{b + ' [as]':>16}" for b in bands)
        + f"{'total [as]':>13}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['design']:<22}{r['z_M_m'] * 1e6:>12.6f}{r['H0_kgm2_s']:>14.5f}"
            f"{r['period_nutation_s'] * 1e3:>11.4f}{r['period_precession_min']:>13.3f}"
            + "".join(f"{r['rms_by_band_arcsec'][b]:>16.6g}" for b in bands)
            + f"{r['rms_total_arcsec']:>13.6g}"
        )
    lines.append(
        "(rms of the acceleration-induced deviation over the horizon; 1 as = 4.85 urad)"
    )
    return "\n".join(lines)


__all__ = ["design_summary", "summary_table"]
