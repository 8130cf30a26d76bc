"""Design spaces: an unconstrained vector of optimisation variables mapped
smoothly into a box of designs (positive quantities through their logarithm,
the torques of real instruments linearly from zero)."""

import itertools

import equinox as eqx
import jax
import jax.numpy as jnp

from .._constraints import constraints_of
from .._custom_types import ScalarLike
from .._validate import positive
from .._x64 import ensure_x64
from ..carrier import Earth, default_earth
from ..gyro import GyroPendulum, fast_gyro_tuning, modes

# Fields whose lower bound may be 0 (then mapped linearly): the torques of
# real instruments, in the design's own ranges (`GyroPendulum.__constraints__`).
_TORQUES = ("damping", "erection", "velocity_correction")
_ALLOWED = ("z_M", "z_M/z_26", "H0", "spin", "A", "C", "m", *_TORQUES)


class DesignSpace(eqx.Module):
    """Maps an unconstrained vector $\\theta$ to a design: each free field is a
    logistic between its bounds, in the logarithm of the field (bounds > 0) or
    in the field itself (a lower bound of 0, allowed for the torques), so
    every $\\theta$ gives a design inside the bounds (no projection, smooth
    gradients).

    **Arguments:**

    - `base`: the design whose other fields stay fixed.
    - `earth`: the Earth (for $\\sqrt{gR}$ in `z_M/z_26`; default `Earth()`).
    - `bounds`: dict field -> (lower, upper) for the free fields, e.g.
        `{"z_M": (1e-7, 1e-2), "H0": (0.1, 10.0)}` [SI units of each field]:
        any of "z_M", "H0", "A", "C", "m" (0 < lower < upper < inf, log map),
        and the torques of real instruments (physics.md 1b) "damping" [N m s]
        and "erection" [N m/rad] (0 <= lower < upper < inf) and
        "velocity_correction" [-] (0 <= lower < upper <= 2), mapped linearly
        where the lower bound is 0 and through the logarithm otherwise.
        Instead of "z_M" one may give "z_M/z_26": $z_M$ relative to the
        fast-gyro tuning (26), $|H_0|/(m\\sqrt{gR})$ [-]. The Schuler valley
        $z_M = z_{\\nu=2}(H_0)$ is then nearly straight along the other axes
        ($z_{\\nu=2}/z_{26} = 1 + O(\\omega_S/\\omega_1)$), which an optimiser
        follows far more easily than the curved valley in $(z_M, H_0)$.
        Instead of "H0" one may give "spin": the rotor spin rate $\\Omega_R$
        [rad/s] of a rotor of axial inertia `rotor_C`, $H_0 = C_R\\Omega_R$
        (`GyroPendulum.from_rotor`); bounds on "A" and "C" bound the rotor and
        housing size.
    - `rotor_C`: the rotor's axial moment of inertia $C_R$ [kg m^2], > 0;
        needed with "spin".

    Every design in the box must be stable, else a `ValueError` naming the
    corner and the mode that grows (checked at the corners with the complex
    modes, `modes(...).verdict()`: they bound k, H0, the damping and the
    erection; erection without enough nutation damping makes the nutation
    grow, so a box whose damping reaches 0 while its erection is > 0 is
    refused).
    """

    base: GyroPendulum
    lower: jax.Array
    upper: jax.Array
    earth: Earth
    rotor_C: jax.Array | None
    fields: tuple[str, ...] = eqx.field(static=True)
    linear: tuple[bool, ...] = eqx.field(static=True)

    def __init__(
        self,
        base: GyroPendulum,
        bounds: dict,
        earth: Earth | None = None,
        rotor_C: ScalarLike | None = None,
    ):
        ensure_x64()
        self.earth = default_earth(earth)
        if not bounds:
            raise ValueError("`bounds` is empty: give at least one free field.")
        if "z_M" in bounds and "z_M/z_26" in bounds:
            raise ValueError("`bounds`: give `z_M` or `z_M/z_26`, not both.")
        if "H0" in bounds and "spin" in bounds:
            raise ValueError(
                "`bounds`: give `H0` or `spin` (H0 = rotor_C spin), not both."
            )
        if "spin" in bounds and rotor_C is None:
            raise ValueError(
                "`bounds` has `spin` but `rotor_C` is not given: H0 = rotor_C * spin "
                "needs the rotor's axial moment of inertia [kg m^2]."
            )
        self.rotor_C = (
            None if rotor_C is None else positive("rotor_C", rotor_C, "kg m^2")
        )
        linear = []
        for f, b in bounds.items():
            if f not in _ALLOWED:
                raise ValueError(
                    f"`bounds`: {f!r} is not a free field; use {_ALLOWED}."
                )
            lo, hi = (float(x) for x in b)
            if f in _TORQUES:
                c = constraints_of(GyroPendulum)[f]
                r_lo, r_hi = (float(x) for x in c.bounds(None))  # numbers
                if not (r_lo <= lo < hi <= r_hi) or not jnp.isfinite(hi):
                    op = "<=" if c.high_inclusive else "<"
                    rng = f"{r_lo:g} <= lower < upper {op} {r_hi:g}"
                    raise ValueError(f"`bounds[{f!r}]` must be {rng}, got {b}.")
            elif not (0 < lo < hi) or not jnp.isfinite(hi):
                raise ValueError(
                    f"`bounds[{f!r}]` must be 0 < lower < upper < inf, got {b}."
                )
            linear.append(lo == 0)
        self.base = base
        self.fields = tuple(bounds)
        self.linear = tuple(linear)
        lo = [float(bounds[f][0]) for f in self.fields]
        hi = [float(bounds[f][1]) for f in self.fields]
        self.lower = self._to_map(jnp.array(lo))
        self.upper = self._to_map(jnp.array(hi))
        self._check_corners()

    def _to_map(self, x):
        lin = jnp.array(self.linear, dtype=bool)
        return jnp.where(lin, x, jnp.log(jnp.where(lin, 1.0, x)))

    def _from_map(self, y):
        lin = jnp.array(self.linear, dtype=bool)
        return jnp.where(lin, y, jnp.exp(y))

    def _check_corners(self):
        for corner in itertools.product((0, 1), repeat=len(self.fields)):
            ends = jnp.where(jnp.array(corner) == 0, self.lower, self.upper)
            vals = {
                f: float(v)
                for f, v in zip(self.fields, self._from_map(ends), strict=True)
            }
            try:
                d = self.to_design(self._theta_of(corner)).replace()
            except ValueError as err:
                raise ValueError(
                    f"`bounds`: a corner of the box is invalid: {err}"
                ) from err
            md = modes(d, self.earth)
            if not bool(md.stable):
                hint = ""
                if float(d.erection) > 0 and not bool(md.nutation_stable):
                    hint = (
                        " Erection without enough nutation damping makes the "
                        "nutation grow: raise the lower bound of `damping` or "
                        "lower the upper bound of `erection`."
                    )
                raise ValueError(
                    f"`bounds`: the design at the corner {vals} is unstable "
                    f"({md.verdict()}); narrow the bounds to stable designs.{hint}"
                )

    def _theta_of(self, corner):
        # A point just inside a corner of the box (the logistic never reaches it).
        return jnp.array([-30.0 if c == 0 else 30.0 for c in corner])

    def to_design(self, theta: jax.Array) -> GyroPendulum:
        """$\\theta$ (shape `(len(fields),)`) -> design."""
        y = self.lower + (self.upper - self.lower) * jax.nn.sigmoid(theta)
        vals = dict(zip(self.fields, self._from_map(y), strict=True))
        if "spin" in vals:
            vals["H0"] = self.rotor_C * vals.pop("spin")
        d = self.base
        fixed = [f for f in vals if f != "z_M/z_26"]
        d = eqx.tree_at(
            lambda d: tuple(getattr(d, f) for f in fixed),
            d,
            tuple(vals[f] for f in fixed),
        )
        if "z_M/z_26" in vals:
            z26 = fast_gyro_tuning(d, self.earth)
            d = eqx.tree_at(lambda d: d.z_M, d, vals["z_M/z_26"] * z26)
        return d

    def _coordinate(self, design, f):
        if f == "z_M/z_26":
            return design.z_M / fast_gyro_tuning(design, self.earth)
        if f == "spin":
            return design.H0 / self.rotor_C
        return getattr(design, f)

    def from_design(self, design: GyroPendulum) -> jax.Array:
        """Design -> $\\theta$ (inverse of `to_design`); the design must be inside."""
        x = jnp.stack([self._coordinate(design, f) for f in self.fields])
        u = (self._to_map(x) - self.lower) / (self.upper - self.lower)
        u = eqx.error_if(u, (u <= 0) | (u >= 1), "design outside the `bounds` box.")
        return jnp.log(u) - jnp.log1p(-u)


__all__ = ["DesignSpace"]
