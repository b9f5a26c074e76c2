"""The ISO 10360-12 reverification figures of an articulated arm, from probed ball centres.

Pure computation (no I/O): the capture and the files are the caller's. Every point is the centre
of the probe ball when it touched the artefact, as the arm computes it (mm, base frame).

- **P_Size**: the diameter of the least-squares sphere through the ball centres of one sphere
  position, less the probe ball's diameter (probe-ball compensation: the centres lie on a sphere
  of radius R + r), minus the sphere's calibrated diameter.
- **P_Form**: the radial range (largest minus smallest distance of a ball centre from the fitted
  centre) of the same points; compensation does not change it.
- **L_Dia**: per articulation the least-squares sphere of its points (diameter free), and the
  diameter of the smallest sphere enclosing those centres (:func:`enclosing_sphere`, Welzl's
  exact algorithm).
- **E_Uni**: per placement and repetition of the length standard, the distance between its two
  ends' ball centres minus the certified length corrected to the temperature by its expansion
  coefficient; the largest in magnitude.

docs/iso10360.md gives the definitions this module follows and the uncertainty and decision
rules of :func:`judge`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armcal.base.errors import ConfigError

#: Fewest points a sphere fit takes: four fix a sphere, a fifth shows its form.
MIN_SPHERE_POINTS = 5
#: Points whose directions from the fitted centre all lie within this half-angle (deg) of their
#: mean direction are a cap too small to fix the sphere's size: ill-conditioned.
MIN_CAP_HALF_ANGLE_DEG = 30.0
#: A length error larger than this (mm) is a gross error: a wrong standard or a wrong length, not
#: an arm's error (an uncalibrated arm is off by a few mm; the default of ``gross_error_mm``).
GROSS_LENGTH_ERROR_MM = 10.0
#: Reference temperature of lengths (ISO 1), deg C.
REFERENCE_TEMPERATURE_C = 20.0
#: The decision rules of :func:`judge` (ISO 14253-1): ``simple`` accepts a figure within its MPE;
#: ``guard-band`` accepts only within the MPE less the figure's U.
DECISION_RULES = ("simple", "guard-band")
#: The four figures, in the order they are reported, with their ISO 10360-12 designations.
DESIGNATIONS = {
    "p_size": "PSize.Sph.1x25::Tact.AArm",
    "p_form": "PForm.Sph.1x25::Tact.AArm",
    "l_dia": "LDia.5x5:Art:Tact.AArm",
    "e_uni": "EUni:Tact.AArm",
}
NAMES = {"p_size": "P_Size", "p_form": "P_Form", "l_dia": "L_Dia", "e_uni": "E_Uni"}


class IllConditionedSphereError(ConfigError):
    """The probed points do not fix a sphere: too few, all in a small cap, or on a circle."""


class GrossLengthError(ConfigError):
    """A standard's measured length is farther from its certified one than a gross error."""


@dataclass(frozen=True)
class SphereFit:
    """A least-squares sphere through ball centres (mm); ``residuals_mm`` radial, signed."""

    centre_mm: np.ndarray
    radius_mm: float
    residuals_mm: np.ndarray

    @property
    def form_mm(self) -> float:
        """The radial range of the points about the sphere."""
        return float(self.residuals_mm.max() - self.residuals_mm.min())


def fit_sphere(points_mm: np.ndarray, label: str = "sphere") -> SphereFit:
    """The least-squares (geometric) sphere through ``points_mm`` (N, 3).

    Started from the algebraic fit (``|p|^2 = 2 c.p + k``, linear), refined by Gauss-Newton on
    the radial distances.

    :raises IllConditionedSphereError: fewer than :data:`MIN_SPHERE_POINTS` points, points in a
        cap narrower than :data:`MIN_CAP_HALF_ANGLE_DEG`, or points that do not fix a sphere
        (coplanar on a circle, collinear); ``label`` names the set.
    """
    p = np.asarray(points_mm, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all():
        raise ConfigError(f"{label}: points must be finite (N, 3) coordinates, got {p.shape}")
    if len(p) < MIN_SPHERE_POINTS:
        raise IllConditionedSphereError(
            f"{label}: a sphere fit needs at least {MIN_SPHERE_POINTS} points, got {len(p)}"
        )
    design = np.column_stack([2.0 * p, np.ones(len(p))])
    scale = np.linalg.norm(p - p.mean(axis=0), axis=1).max()
    if not scale > 0 or np.linalg.cond(design / [scale, scale, scale, 1]) > 1e8:
        raise IllConditionedSphereError(
            f"{label}: the {len(p)} points do not fix a sphere (coplanar or collinear): probe "
            "them spread over the reachable hemisphere"
        )
    solution = np.linalg.lstsq(design, (p**2).sum(axis=1), rcond=None)[0]
    centre = solution[:3]
    for _ in range(50):
        diff = p - centre
        dist = np.linalg.norm(diff, axis=1)
        radius = dist.mean()
        jac = np.column_stack([-diff / dist[:, None], -np.ones(len(p))])
        step = np.linalg.lstsq(jac, -(dist - radius), rcond=None)[0]
        centre = centre + step[:3]
        if np.abs(step).max() < 1e-12:
            break
    dist = np.linalg.norm(p - centre, axis=1)
    radius = float(dist.mean())
    directions = (p - centre) / dist[:, None]
    mean_direction = directions.mean(axis=0)
    norm = np.linalg.norm(mean_direction)
    if norm > 0:
        cosines = directions @ (mean_direction / norm)
        half_angle = float(np.degrees(np.arccos(np.clip(cosines.min(), -1.0, 1.0))))
        if half_angle < MIN_CAP_HALF_ANGLE_DEG:
            raise IllConditionedSphereError(
                f"{label}: the {len(p)} points lie within {half_angle:.1f} deg of one direction "
                f"from the centre (all on one side; at least {MIN_CAP_HALF_ANGLE_DEG:g} deg "
                "needed): spread them over the reachable hemisphere"
            )
    return SphereFit(centre, radius, dist - radius)


def check_diameter(value_mm: float, name: str) -> float:
    """:raises ConfigError: a diameter that is not a positive finite number of mm."""
    if not (isinstance(value_mm, int | float) and np.isfinite(value_mm) and value_mm > 0):
        raise ConfigError(f"{name} must be a positive diameter in mm, got {value_mm!r}")
    return float(value_mm)


@dataclass(frozen=True)
class SizeForm:
    """P_Size and P_Form at one sphere position (mm)."""

    position: str
    fit: SphereFit
    diameter_mm: float
    size_error_mm: float
    form_mm: float


def size_and_form(
    points_mm: np.ndarray,
    sphere_diameter_mm: float,
    probe_diameter_mm: float,
    position: str = "1",
) -> SizeForm:
    """P_Size and P_Form of ball centres probed on a sphere of calibrated ``sphere_diameter_mm``
    with a probe ball of ``probe_diameter_mm``.

    :raises ConfigError: a diameter that is not positive; :class:`IllConditionedSphereError`.
    """
    sphere = check_diameter(sphere_diameter_mm, "the reference sphere's diameter")
    probe = check_diameter(probe_diameter_mm, "the probe ball's diameter")
    fit = fit_sphere(points_mm, f"sphere position {position}")
    diameter = 2.0 * fit.radius_mm - probe
    return SizeForm(position, fit, diameter, diameter - sphere, fit.form_mm)


def enclosing_sphere(points_mm: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest sphere holding every point (N, 3): ``(centre, radius)``, exact.

    Welzl's algorithm (move-to-front, iterative over the support set): the sphere is fixed by at
    most four of the points on its surface.
    """
    p = [np.asarray(q, dtype=float) for q in np.asarray(points_mm, dtype=float)]
    if not p:
        raise ConfigError("the smallest enclosing sphere of no points")
    return _welzl(p, [], len(p))


def _welzl(
    points: list[np.ndarray], boundary: list[np.ndarray], n: int
) -> tuple[np.ndarray, float]:
    if n == 0 or len(boundary) == 4:
        return _circumsphere(boundary)
    centre, radius = _welzl(points, boundary, n - 1)
    q = points[n - 1]
    if radius >= 0 and np.linalg.norm(q - centre) <= radius * (1 + 1e-12) + 1e-12:
        return centre, radius
    return _welzl(points, [*boundary, q], n - 1)


def _circumsphere(boundary: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
    """The smallest sphere with every point of ``boundary`` (0 to 4) on its surface; the empty
    set's has radius -1 (it holds nothing)."""
    if not boundary:
        return np.zeros(3), -1.0
    a = boundary[0]
    if len(boundary) == 1:
        return a.copy(), 0.0
    # centre = a + sum t_i (b_i - a) in the span of the edges: (c - a).(b_i - a) = |b_i - a|^2 / 2
    edges = np.array([b - a for b in boundary[1:]])
    gram = edges @ edges.T
    rhs = 0.5 * (edges**2).sum(axis=1)
    t = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    centre = a + t @ edges
    return centre, float(np.linalg.norm(a - centre))


@dataclass(frozen=True)
class Articulated:
    """L_Dia: each articulation's fitted centre (mm) and the enclosing sphere's diameter."""

    articulations: tuple[str, ...]
    centres_mm: np.ndarray
    fits: tuple[SphereFit, ...]
    enclosing_centre_mm: np.ndarray
    l_dia_mm: float


def articulated_location(
    sets_mm: Sequence[np.ndarray], articulations: Sequence[str] | None = None
) -> Articulated:
    """L_Dia of one sphere probed in several articulations: ``sets_mm[i]`` the ball centres of
    articulation i (its centre fitted with the diameter free).

    :raises ConfigError: fewer than two articulations; :class:`IllConditionedSphereError`.
    """
    names = tuple(articulations or [str(i + 1) for i in range(len(sets_mm))])
    if len(sets_mm) < 2 or len(names) != len(sets_mm):
        raise ConfigError(f"L_Dia needs two or more named articulations, got {len(sets_mm)}")
    fits = tuple(fit_sphere(s, f"articulation {n}") for s, n in zip(sets_mm, names, strict=True))
    centres = np.array([f.centre_mm for f in fits])
    centre, radius = enclosing_sphere(centres)
    return Articulated(names, centres, fits, centre, 2.0 * radius)


@dataclass(frozen=True)
class LengthStandard:
    """A calibrated length standard: lengths at 20 deg C (mm) by name, U (k = 2, um), the
    expansion coefficient (1/K) and its uncertainty, identity and calibration date (ISO)."""

    lengths_mm: dict[str, float]
    uncertainty_um: float
    expansion_per_k: float = 11.5e-6
    identity: str = ""
    calibrated: str = ""

    def length_at(self, name: str, temperature_c: float) -> float:
        """The certified length ``name`` at ``temperature_c`` (the standard at that temperature)."""
        return self.lengths_mm[name] * (
            1.0 + self.expansion_per_k * (temperature_c - REFERENCE_TEMPERATURE_C)
        )


@dataclass(frozen=True)
class LengthMeasurement:
    """One measurement of a test length: its placement, repetition and two ends (mm)."""

    placement: str
    repetition: int
    length: str
    end_a_mm: np.ndarray
    end_b_mm: np.ndarray


@dataclass(frozen=True)
class LengthError:
    placement: str
    repetition: int
    length: str
    certified_mm: float
    measured_mm: float
    error_mm: float


def length_errors(
    measurements: Sequence[LengthMeasurement],
    standard: LengthStandard,
    temperature_c: float = REFERENCE_TEMPERATURE_C,
    gross_error_mm: float = GROSS_LENGTH_ERROR_MM,
) -> tuple[LengthError, ...]:
    """Measured minus certified (at ``temperature_c``) length of each measurement.

    :raises GrossLengthError: a measurement off by more than ``gross_error_mm`` (named, with its
        lengths); :raises ConfigError: a length the standard does not have, or none measured.
    """
    if not measurements:
        raise ConfigError("E_Uni needs at least one measured length")
    out = []
    for m in measurements:
        if m.length not in standard.lengths_mm:
            known = ", ".join(standard.lengths_mm) or "none"
            raise ConfigError(
                f"placement {m.placement}: no certified length {m.length!r} ({known})"
            )
        certified = standard.length_at(m.length, temperature_c)
        measured = float(np.linalg.norm(np.asarray(m.end_b_mm) - np.asarray(m.end_a_mm)))
        error = measured - certified
        if abs(error) > gross_error_mm:
            raise GrossLengthError(
                f"placement {m.placement}, repetition {m.repetition}: measured {measured:.4f} mm "
                f"against the certified {certified:.4f} mm (length {m.length}), off by "
                f"{error:+.4f} mm, beyond the gross-error limit {gross_error_mm:g} mm: check "
                "the standard, its certified length and that both ends were seated"
            )
        out.append(LengthError(m.placement, m.repetition, m.length, certified, measured, error))
    return tuple(out)


@dataclass(frozen=True)
class Figure:
    """One figure judged: value, MPE and U (k = 2) in um, the decision."""

    key: str
    value_um: float
    mpe_um: float
    u_um: float
    rule: str

    @property
    def name(self) -> str:
        return NAMES[self.key]

    @property
    def designation(self) -> str:
        return DESIGNATIONS[self.key]

    @property
    def limit_um(self) -> float:
        """The largest |value| accepted under the rule."""
        return self.mpe_um - self.u_um if self.rule == "guard-band" else self.mpe_um

    @property
    def passed(self) -> bool:
        return abs(self.value_um) <= self.limit_um

    @property
    def word(self) -> str:
        return "PASS" if self.passed else "FAIL"

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "name": self.name,
            "designation": self.designation,
            "value_um": self.value_um,
            "mpe_um": self.mpe_um,
            "u_um": self.u_um,
            "k": 2,
            "rule": self.rule,
            "limit_um": self.limit_um,
            "passed": self.passed,
        }


def check_mpes(mpe_um: dict[str, float]) -> None:
    """:raises ConfigError: an MPE missing or not positive."""
    for key in DESIGNATIONS:
        value = mpe_um.get(key)
        if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
            raise ConfigError(
                f"the MPE of {NAMES[key]} must be a positive number of um, got {value!r}"
            )


def check_rule(rule: str) -> str:
    if rule not in DECISION_RULES:
        raise ConfigError(f"decision rule {rule!r}: one of {', '.join(DECISION_RULES)}")
    return rule


@dataclass(frozen=True)
class Uncertainties:
    """What the artefacts contribute to each figure's U (k = 2, um)."""

    sphere_diameter_um: float
    sphere_form_um: float
    length_um: float
    temperature_u_k: float = 0.5
    """Standard uncertainty of the standard's temperature (K)."""

    def e_uni_um(self, length_mm: float, expansion_per_k: float) -> float:
        """U of a length error: the standard's calibration and, at k = 2, its temperature."""
        thermal_um = 2.0 * length_mm * expansion_per_k * self.temperature_u_k * 1000.0
        return float(np.hypot(self.length_um, thermal_um))


def judge(
    size_form: Sequence[SizeForm],
    articulated: Articulated,
    lengths: Sequence[LengthError],
    standard: LengthStandard,
    mpe_um: dict[str, float],
    uncertainties: Uncertainties,
    rule: str = "simple",
) -> tuple[Figure, ...]:
    """The four figures against their MPEs: P_Size the largest in magnitude over the sphere
    positions, P_Form the largest, L_Dia, E_Uni the largest length error in magnitude."""
    check_mpes(mpe_um)
    check_rule(rule)
    worst_size = max(size_form, key=lambda s: abs(s.size_error_mm))
    worst_form = max(s.form_mm for s in size_form)
    worst_length = max(lengths, key=lambda e: abs(e.error_mm))
    u = uncertainties
    values = {
        "p_size": (1000.0 * worst_size.size_error_mm, u.sphere_diameter_um),
        "p_form": (1000.0 * worst_form, u.sphere_form_um),
        "l_dia": (1000.0 * articulated.l_dia_mm, u.sphere_form_um),
        "e_uni": (
            1000.0 * worst_length.error_mm,
            u.e_uni_um(worst_length.certified_mm, standard.expansion_per_k),
        ),
    }
    return tuple(
        Figure(key, value, float(mpe_um[key]), float(uu), rule)
        for key, (value, uu) in values.items()
    )


#: A profile's ``[specification]`` keys (the ``armcal reverify`` options' names, ``_`` for
#: ``-``) and what each takes: ``positive`` and ``nonnegative`` numbers, ``days`` (an integer
#: 1..3660), ``rule`` (one of :data:`DECISION_RULES`), ``date`` (YYYY-MM-DD), ``text``.
SPECIFICATION_KEYS = {
    **{f"mpe_{key}_um": "positive" for key in DESIGNATIONS},
    "decision_rule": "rule",
    "interval_days": "days",
    "sphere_diameter_mm": "positive",
    "sphere_u_um": "nonnegative",
    "sphere_form_um": "nonnegative",
    "sphere_id": "text",
    "sphere_calibrated": "date",
    "probe_diameter_mm": "positive",
    "length_mm": "positive",
    "length_u_um": "nonnegative",
    "expansion_per_k": "nonnegative",
    "standard_id": "text",
    "standard_calibrated": "date",
}


def _finite_number(value: object) -> bool:
    """A TOML number that is a finite float (an integer too large for one is not)."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def check_specification(section: object, where: str) -> None:
    """:raises ConfigError: a ``[specification]`` that is not a table, an unknown key, or a
    value its key does not take (named)."""
    if not isinstance(section, dict):
        raise ConfigError(f"{where}: [specification] must be a table")
    for key, value in section.items():
        kind = SPECIFICATION_KEYS.get(key)
        if kind is None:
            raise ConfigError(
                f"{where}: [specification] {key}: not a setting ({', '.join(SPECIFICATION_KEYS)})"
            )
        number = _finite_number(value)
        ok = {
            "positive": number and value > 0,
            "nonnegative": number and value >= 0,
            "days": isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 3660,
            "rule": value in DECISION_RULES,
            "date": isinstance(value, str) and _is_date(value),
            "text": isinstance(value, str),
        }[kind]
        if not ok:
            raise ConfigError(f"{where}: [specification] {key} = {value!r}: must be {kind}")


def _is_date(text: str) -> bool:
    try:
        np.datetime64(text, "D")
    except ValueError:
        return False
    return len(text) == 10
