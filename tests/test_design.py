"""Parameter objects: validation that names the parameter, x64 policy, pytrees."""

import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

GOOD = dict(m=2.0, A=4e-3, C=3e-3, z_M=2.5e-5, H0=2.5)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("m", -1.0, "`m` must be finite and > 0 kg"),
        ("m", 0.0, "`m` must be finite and > 0 kg"),
        ("m", float("nan"), "`m`"),
        ("A", 0.0, "`A` must be finite and > 0 kg m^2"),
        ("A", -4e-3, "`A`"),
        ("C", -1e-3, "`C` must be finite and in [0, 2 A - 2 m z_M^2] kg m^2"),
        ("C", 9e-3, "`C` must be finite and in [0, 2 A - 2 m z_M^2] kg m^2"),
        ("C", float("nan"), "`C`"),
        ("z_M", float("inf"), "`z_M` must be finite"),
        ("H0", float("nan"), "`H0` must be finite"),
        ("m", [1.0, 2.0], "`m` must be a scalar"),
        ("A", "heavy", "`A` must be a real number"),
    ],
)
def test_design_rejects_bad_input(field, value, words):
    with pytest.raises(ValueError) as err:
        sj.GyroPendulum(**{**GOOD, field: value})
    assert words in str(err.value)


@pytest.mark.parametrize(
    "field, value",
    [("R", -1.0), ("R", 0.0), ("g", 0.0), ("g", float("nan")), ("Omega", float("inf"))],
)
def test_earth_rejects_bad_input(field, value):
    with pytest.raises(ValueError, match=f"`{field}` must be finite"):
        sj.Earth(**{field: value})


def test_bad_input_under_jit_raises():
    make = jax.jit(lambda m: sj.GyroPendulum(**{**GOOD, "m": m}).m)
    assert float(make(3.0)) == 3.0
    with pytest.raises(Exception, match="`m` must be finite and > 0 kg"):
        make(-3.0).block_until_ready()


def test_fields_are_float64_arrays_and_module_is_immutable():
    d = sj.GyroPendulum(m=2, A=1, C=1, z_M=0, H0=0)  # ints are converted
    for leaf in jax.tree_util.tree_leaves(d):
        assert leaf.dtype == jnp.float64 and leaf.shape == ()
    with pytest.raises(AttributeError):
        d.m = 3.0
    assert eqx.tree_equal(d.replace(m=2.0), d)


def test_from_rotor():
    d = sj.GyroPendulum.from_rotor(
        rotor_mass=1.5,
        rotor_A=2e-3,
        rotor_C=1e-3,
        spin=2500.0,
        housing_mass=0.5,
        housing_A=2e-3,
        housing_C=5e-4,
        z_M=1e-5,
    )
    assert float(d.m) == 2.0 and float(d.A) == 4e-3
    assert float(d.C) == pytest.approx(1.5e-3, rel=1e-15)
    assert float(d.H0) == pytest.approx(2.5, rel=1e-15)
    with pytest.raises(ValueError, match="`rotor_C`"):
        sj.GyroPendulum.from_rotor(rotor_mass=1.0, rotor_A=1.0, rotor_C=0.0, spin=1.0)
    with pytest.raises(ValueError, match="`housing_mass`"):
        sj.GyroPendulum.from_rotor(
            rotor_mass=1.0, rotor_A=1.0, rotor_C=1.0, spin=1.0, housing_mass=-1.0
        )


def test_earth_defaults_reproduce_magnus():
    e = sj.Earth()
    assert float(e.orbital_speed) == pytest.approx(7905.66, abs=0.01)
    assert float(e.schuler_period) == pytest.approx(5063.48, abs=0.01)


def test_float32_mode_is_refused_with_instructions():
    code = (
        "import schuler_jax as sj\n"
        "try:\n"
        "    sj.GyroPendulum(m=1.0, A=1.0, C=1.0)\n"
        "except sj.Float64RequiredError as e:\n"
        "    print('REFUSED', e)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    assert out.startswith("REFUSED")
    assert "jax_enable_x64" in out


# --- constraints: stated once, read by the study ---------------------------

# (class, field) -> a call building the class with the field at a value (by
# default an allowed one): the constraints of the class must allow exactly
# what its constructor allows.
_BUILD = {
    ("GyroPendulum", "m"): lambda v: sj.GyroPendulum(**{**GOOD, "m": v}),
    ("GyroPendulum", "A"): lambda v: sj.GyroPendulum(**{**GOOD, "A": v}),
    ("GyroPendulum", "C"): lambda v=1e-3: sj.GyroPendulum(**{**GOOD, "C": v}),
    ("Earth", "R"): lambda v: sj.Earth(R=v),
    ("Earth", "g"): lambda v: sj.Earth(g=v),
    ("AtRest", "lat_deg"): lambda v: sj.AtRest(v),
    ("Course", "speed"): lambda v: sj.Course(45.0, speed=v),
    ("GreatCircleCourse", "lat_deg"): lambda v: sj.GreatCircleCourse(v),
    ("Turn", "rate"): lambda v: sj.Turn(0.0, 90.0, rate=v),
    ("SpeedChange", "duration"): lambda v: sj.SpeedChange(0.0, 1.0, v),
    ("LogNormalBand", "width"): lambda v: sj.LogNormalBand(0.1, 10.0, width=v),
    ("WaveBand", "gamma"): lambda v: sj.WaveBand(0.1, gamma=v),
    ("WaveBand", "asymmetry"): lambda v: sj.WaveBand(0.1, asymmetry=v),
    ("Roll", "period"): lambda v: sj.Roll(1.0, v),
    ("Heave", "amplitude"): lambda v: sj.Heave(v, 5.0),
}


@pytest.mark.parametrize(
    "cls_name, field", list(_BUILD), ids=[".".join(k) for k in _BUILD]
)
def test_constraints_allow_what_the_constructor_allows(cls_name, field):
    build = _BUILD[(cls_name, field)]
    cs = sj.constraints_of(getattr(sj, cls_name))
    c = cs[field]
    obj = build() if field == "C" else build(1.0)
    ends = [x for x in (c.low, c.high) if isinstance(x, float) and np.isfinite(x)]
    if isinstance(c.high, str):  # C in [0, 2 A]
        ends.append(float(c.bounds(obj)[1]))
    assert ends, c
    for end in ends:
        for v in (end - 1e-9 * max(1.0, abs(end)), end, end + 1e-9 * max(1, abs(end))):
            change = {field: np.float64(v)}
            allowed = all(bool(jnp.all(o.holds(obj, change))) for o in cs.values())
            try:
                build(v)
                built = True
            except ValueError:
                built = False
            assert allowed == built, (c, v)
    assert not bool(cs[field].holds(obj, {field: np.float64(np.nan)}))


def test_constraints_of_reads_the_class_attribute():
    class Rod(eqx.Module):
        L: jax.Array
        k: jax.Array
        __constraints__ = {
            "L": ("m", "(0, 10]", "length"),
            "k": ("N/m", "[0.5 L, inf)", "stiffness, at least half the length"),
        }

    rod = Rod(jnp.asarray(2.0), jnp.asarray(1.5))
    cs = sj.constraints_of(rod)
    assert cs == sj.constraints_of(Rod)
    L, k = cs["L"], cs["k"]
    assert isinstance(L, sj.Constraint)
    assert (L.unit, L.low, L.high, L.low_inclusive, L.high_inclusive) == (
        "m",
        0.0,
        10.0,
        False,
        True,
    )
    assert L.range == "(0, 10] m" and k.interval == "[0.5 L, inf)"
    assert [float(b) for b in k.bounds(rod)] == [1.0, np.inf]
    assert bool(k.holds(rod)) and not bool(k.holds(rod, {"L": np.float64(4.0)}))
    assert sj.constraints_of(sj.GyroPendulum(**GOOD))["H0"].unit == "kg m^2/s"

    class Bad(eqx.Module):
        x: jax.Array
        __constraints__ = {"x": ("m", "0 < x < 1", "")}

    with pytest.raises(ValueError, match=r"`Bad.__constraints__\['x'\]`"):
        sj.constraints_of(Bad)


# --- the torques of real instruments (physics.md 1b) -----------------------


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("damping", -1e-3, "`damping` must be finite and >= 0 N m s"),
        ("damping", float("inf"), "`damping` must be finite"),
        ("erection", -1.0, "`erection` must be finite and >= 0 N m/rad"),
        ("erection", float("nan"), "`erection`"),
        ("erection_limit", 0.0, "`erection_limit` must be finite and > 0 rad, or inf"),
        ("erection_limit", float("nan"), "`erection_limit`"),
        ("velocity_correction", 2.5, "`velocity_correction` must be finite and in [0, 2]"),
        ("velocity_correction", -0.1, "`velocity_correction`"),
        ("damping", [1.0, 2.0], "`damping` must be a scalar"),
    ],
)  # fmt: skip
def test_torques_reject_bad_input(field, value, words):
    with pytest.raises(ValueError) as err:
        sj.GyroPendulum(**GOOD, **{field: value})
    assert words in str(err.value)


def test_torques_default_to_zero_are_float64_and_travel_with_the_design():
    d = sj.GyroPendulum(**GOOD)
    assert float(d.damping) == float(d.erection) == float(d.velocity_correction) == 0
    assert float(d.erection_limit) == float("inf") and bool(d.undamped)
    t = d.replace(damping=1e-3, erection=2e-3, erection_limit=0.01)
    t = t.replace(velocity_correction=1.0)
    assert float(t.damping) == 1e-3 and float(t.erection_limit) == 0.01
    assert not bool(t.undamped)
    for leaf in jax.tree_util.tree_leaves(t):
        assert leaf.dtype == jnp.float64 and leaf.shape == ()
    r = sj.GyroPendulum.from_rotor(
        rotor_mass=1.0, rotor_A=1.0, rotor_C=1.0, spin=1.0, damping=0.5
    )
    assert float(r.damping) == 0.5
    with pytest.raises(ValueError, match="not fields of GyroPendulum"):
        d.replace(dampng=1.0)
    # vmappable and differentiable like every other field; checked under jit.
    batch = jax.vmap(lambda c: sj.GyroPendulum(**GOOD, damping=c))(
        jnp.array([0.0, 1.0])
    )
    assert batch.damping.shape == (2,) and batch.erection.shape == (2,)
    g = jax.grad(lambda c: sj.modes(d.replace(damping=c)).root_nutation.imag)(1e-3)
    assert float(g) > 0
    make = jax.jit(
        lambda s: sj.GyroPendulum(**GOOD, velocity_correction=s).velocity_correction
    )
    with pytest.raises(Exception, match="`velocity_correction` must be finite"):
        make(3.0).block_until_ready()


# --- a rigid body: C <= 2 (A - m z_M^2) ------------------------------------


def test_the_rigid_body_constraint_is_the_parallel_axis_theorem():
    # A disc (lamina) of mass 1 kg and radius 2 m, hung on its axis 0.5 m
    # above its centre: A = m r^2/4 + m z^2 = 1.25, C = m r^2/2 = 2; about its
    # centre its moments are (1, 1, 2), the triangle inequality's equality.
    # Every number here is exact in binary, so the boundary is exact too.
    disc = sj.GyroPendulum(m=1.0, A=1.25, C=2.0, z_M=0.5)
    assert float(disc.C) == 2.0
    for bad in (dict(A=1.25 - 1e-12), dict(z_M=0.5 + 1e-12), dict(C=2.0 + 1e-12)):
        with pytest.raises(ValueError, match=r"`C` must be finite and in \[0, 2 A"):
            sj.GyroPendulum(**{**dict(m=1.0, A=1.25, C=2.0, z_M=0.5), **bad})
    # A solid sphere of radius r hung from its surface: A = 7/5 m r^2, C = 2/5
    # m r^2, z_M = r; allowed with room, and M above A (z_M < 0) alike.
    r = 0.1
    sj.GyroPendulum(m=3.0, A=1.4 * 3 * r**2, C=0.4 * 3 * r**2, z_M=r)
    sj.GyroPendulum(m=3.0, A=1.4 * 3 * r**2, C=0.4 * 3 * r**2, z_M=-r)
    # The largest |z_M| of a design is sqrt((A - C/2)/m), either sign.
    z_max = np.sqrt((GOOD["A"] - GOOD["C"] / 2) / GOOD["m"])
    for sign in (1, -1):
        sj.GyroPendulum(**{**GOOD, "z_M": sign * z_max * (1 - 1e-9)})
        with pytest.raises(ValueError) as err:
            sj.GyroPendulum(**{**GOOD, "z_M": sign * z_max * (1 + 1e-9)})
        assert "for A = 0.004, m = 2, z_M = " in str(err.value)


def test_the_rigid_body_constraint_under_jit_and_vmap():
    # Traced, the check travels with `C` (as every check with its field):
    # anything computed from the design uses it, e.g. the stiffness.
    make = jax.jit(lambda z: sj.stiffness(sj.GyroPendulum(**{**GOOD, "z_M": z})))
    assert np.isfinite(float(make(1e-4)))
    with pytest.raises(Exception, match=r"`C` must be finite and in \[0, 2 A"):
        make(1.0).block_until_ready()
    ok = jax.vmap(
        lambda z: sj.constraints_of(sj.GyroPendulum)["C"].holds(
            sj.GyroPendulum(**GOOD), {"z_M": z}
        )
    )(jnp.array([0.0, 0.035, 0.036]))
    assert ok.tolist() == [True, True, False]  # z_max = 0.0354 m


def test_from_rotor_checks_each_part_alone():
    parts = dict(rotor_mass=1.2, rotor_A=1.5e-3, rotor_C=1e-3, spin=2500.0,
                 housing_mass=0.8, housing_A=2.5e-3, housing_C=5e-4)  # fmt: skip
    sj.GyroPendulum.from_rotor(**parts)
    # Each would pass as a sum (m = 0.6 kg, A = 1.5e-3 kg m^2 > 0, ...).
    for field, value, words in [
        ("rotor_mass", -0.2, "`rotor_mass` must be finite and > 0 kg (mass of the"),
        ("rotor_A", -1e-3, "`rotor_A` must be finite and > 0 kg m^2"),
        ("rotor_C", 3.1e-3, "`rotor_C` must be finite and in (0, 2 rotor_A] kg m^2"),
        ("housing_mass", -0.1, "`housing_mass` must be finite and >= 0 kg"),
        ("housing_C", 5.1e-3, "`housing_C` must be finite and in [0, 2 housing_A]"),
    ]:
        with pytest.raises(ValueError) as err:
            sj.GyroPendulum.from_rotor(**{**parts, field: value})
        assert str(err.value).startswith(words), err.value


def test_constraint_ends_are_polynomials_in_fields():
    class Body(eqx.Module):
        m: jax.Array
        A: jax.Array
        z: jax.Array
        lim: jax.Array
        __constraints__ = {
            "A": ("kg m^2", "[m z^2 + 0.5 m, inf)", ""),
            "lim": ("rad", "(0, inf]", "a limit; inf: none"),
        }

    b = Body(*(jnp.asarray(x) for x in (2.0, 3.0, 1.0, np.inf)))
    cs = sj.constraints_of(b)
    A, lim = cs["A"], cs["lim"]
    assert A.fields() == ("m", "z") and A.interval == "[m z^2 + 0.5 m, inf)"
    assert float(A.bounds(b)[0]) == 2.0 * 1.0 + 0.5 * 2.0
    assert bool(A.holds(b)) and not bool(A.holds(b, {"z": np.float64(1.1)}))
    assert A.words == ">= m z^2 + 0.5 m kg m^2" and lim.words == "> 0 rad, or inf"
    assert bool(lim.holds(b)) and not bool(lim.holds(b, {"lim": np.float64(np.nan)}))
    assert not bool(lim.holds(b, {"lim": np.float64(-np.inf)}))

    class Bad(eqx.Module):
        x: jax.Array
        __constraints__ = {"x": ("m", "[0, 2 A +]", "")}

    with pytest.raises(ValueError, match="polynomial in fields"):
        sj.constraints_of(Bad)


def test_tuning_reads_the_same_constraint():
    # H0 = 1e6 kg m^2/s asks for z_M = 63 m: computed, and flagged infeasible.
    tn = sj.tuning(sj.GyroPendulum(**{**GOOD, "H0": 1e6}))
    assert float(tn.z_M_nu2) == pytest.approx(63.2458, rel=1e-5)
    assert not bool(tn.feasible) and bool(tn.body_stable)
    assert "infeasible" in tn.verdict()
    fine = sj.tuning(sj.GyroPendulum(**GOOD))
    assert bool(fine.feasible & fine.stable & fine.body_stable) and fine.verdict() == ""
    assert not bool(sj.tuning(sj.GyroPendulum(**{**GOOD, "C": 6e-3})).body_stable)
    # The flag is the constructor's constraint: feasible exactly when buildable.
    for H0 in (1e2, 1e3, 2e3):
        tn = sj.tuning(sj.GyroPendulum(**{**GOOD, "H0": H0}))
        try:
            sj.GyroPendulum(**{**GOOD, "H0": H0, "z_M": tn.z_M_nu2})
            built = True
        except ValueError:
            built = False
        assert built == bool(tn.feasible), H0
