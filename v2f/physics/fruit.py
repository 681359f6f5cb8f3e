"""Constitutive model of a date fruit squeezed between two rigid plates (or two gripper pads).

The model, each term with its source or marked as an assumption:

* Elastic flesh: two-plate elliptical Hertz contact (Johnson 1985) on the pinch radii R1 = Y0/2, R1' = Z0^2/(2 Y0),
  corrected for the pit by the bonded thin-layer factor of Dimitriadis et al. (2002, Biophys. J. 82:2798),
  phi(chi) = 1 + 1.133 chi + 1.283 chi^2 + 0.769 chi^3 + 0.0975 chi^4 with chi = sqrt(R_e delta) / h, h the flesh
  thickness between skin and pit.
* Viscoelasticity: a one-arm Prony series G(t) = E_inf + E_1 exp(-t / tau) in the Lee-Radok hereditary integral over
  the unit-modulus Hertz force; Maxwell-type models fit date stress relaxation (e.g. Shafaei et al. 2016 for Mazafati).
  Lee-Radok is exact for a growing contact; using it while unloading is an approximation.
* Skin: a linear membrane stiffness k_skin in parallel (assumption; no date skin data were reachable).
* Bioyield: cells rupture when the half-space Hertz peak pressure reaches p_y (the maximum subsurface shear 0.31 p0
  reaching the tissue's shear strength, the bruise criterion of Mohsenin). Incipient damage from the linear limit
  D_LL = lambda D_y grows quadratically so that the curve's slope vanishes at D_y (the ASAE S368 bioyield definition);
  past D_y the force drops by `post_yield_drop` (assumption), past the rupture deformation D_R = rho D_y by
  `rupture_drop` (skin puncture; assumption).
* Residual deformation: a permanent set of `set_fraction` of the peak deformation below bioyield and
  `plastic_fraction` of the excess above it (assumption), unloading along a shifted Hertz law (Johnson 1985, 6.2),
  plus delayed viscoelastic recovery with retardation time tau_r (assumption).

All quantities are SI. Every array attribute broadcasts over a batch of fruits, so one `FruitBody` can stand for the
whole virtual lab or for the single fruit of a twin episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from v2f import exact
from v2f.physics.geometry import equivalent_radius_m, pinch_radii_m
from v2f.physics.hertz import FloatArray, effective_modulus_pa, unit_force_contact

_POST_YIELD_WIDTH = 0.05  # width of the post-bioyield drop, as a fraction of D_y
_RUPTURE_WIDTH = 0.02  # width of the rupture drop, as a fraction of D_y


@dataclass(frozen=True)
class FruitMaterial:
    """Mechanical parameters; each field is a scalar or an array over fruits."""

    relaxed_modulus_pa: ArrayLike  # E_inf, long-term Young's modulus of the flesh
    poisson_ratio: ArrayLike
    maxwell_modulus_ratio: ArrayLike  # E_1 / E_inf
    relaxation_time_s: ArrayLike  # tau of the Maxwell arm
    bioyield_pressure_pa: ArrayLike  # peak Hertz pressure p_y at cell rupture
    skin_stiffness_n_per_m: ArrayLike
    flesh_thickness_m: ArrayLike  # skin to pit
    linear_limit_fraction: ArrayLike = 0.55  # lambda = D_LL / D_y
    post_yield_drop: ArrayLike = 0.25
    rupture_ratio: ArrayLike = 2.2  # rho = D_R / D_y
    rupture_drop: ArrayLike = 0.45
    set_fraction: ArrayLike = 0.08
    plastic_fraction: ArrayLike = 0.7
    retardation_time_s: ArrayLike = 30.0


def _thin_layer_factor(chi: FloatArray) -> FloatArray:
    return 1.0 + chi * (1.133 + chi * (1.283 + chi * (0.769 + chi * 0.0975)))


def _incipient_damage_at_yield(linear_limit_fraction: FloatArray) -> FloatArray:
    """Damage at D_y that makes d/dD[(1 - d) D^1.5] vanish there for quadratic growth from D_LL."""
    span = 1.5 * (1.0 - linear_limit_fraction)
    return span / (2.0 + span)


@dataclass
class FruitBody:
    """A batch of fruits between two plates, with the loading history each has seen.

    Call `step` with the plate-to-plate deformation D (m) at each time step; it returns the force (N).
    """

    width_m: ArrayLike
    length_m: ArrayLike
    material: FruitMaterial
    _state: dict[str, FloatArray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        m = self.material
        width = np.atleast_1d(np.asarray(self.width_m, float))
        length = np.broadcast_to(np.asarray(self.length_m, float), width.shape)
        self.n = width.size
        r1, r1p = pinch_radii_m(width, length)
        self.equivalent_radius_m = equivalent_radius_m(width, length)
        e_inf = self._arr(m.relaxed_modulus_pa)
        nu = self._arr(m.poisson_ratio)
        self.e_star_relaxed_pa = effective_modulus_pa(e_inf, nu)
        self.e_star_maxwell_pa = self.e_star_relaxed_pa * self._arr(m.maxwell_modulus_ratio)
        # Indentation and semi-axes per contact at 1 N with E* = 1 Pa; the geometry sets the shape of the ellipse.
        unit = np.array([unit_force_contact(a, b, 1.0) for a, b in zip(r1, r1p, strict=True)])
        self._unit_indentation = unit[:, 2]
        # Peak pressure p0 = p0_1 E*^(2/3) F^(1/3) and delta = d_1 E*^(-2/3) F^(2/3) give delta_y = d_1 (p_y / (p0_1 E*))^2.
        p0_unit = 3.0 / (2.0 * np.pi * unit[:, 0] * unit[:, 1])
        p_y = self._arr(m.bioyield_pressure_pa)
        self.bioyield_deformation_m = 2.0 * self._unit_indentation * (p_y / (p0_unit * self.e_star_relaxed_pa)) ** 2
        self.linear_limit_deformation_m = self._arr(m.linear_limit_fraction) * self.bioyield_deformation_m
        self.rupture_deformation_m = self._arr(m.rupture_ratio) * self.bioyield_deformation_m
        self.reset()

    def _arr(self, value: ArrayLike) -> FloatArray:
        return np.broadcast_to(np.asarray(value, float), (self.n,)).astype(float)

    def reset(self) -> None:
        """Forget the loading history: an intact, unloaded fruit."""
        zeros = np.zeros(self.n)
        self._state = {
            "peak_deformation_m": zeros.copy(),
            "peak_elastic_force_n": zeros.copy(),  # unit-modulus flesh force at the peak
            "elastic_force_n": zeros.copy(),
            "maxwell_force_n": zeros.copy(),  # hereditary integral of the Maxwell arm, unit modulus
            "loaded_time_s": zeros.copy(),
        }

    # --- elastic parts ---------------------------------------------------------------------------------------------

    def unit_flesh_force_n(self, deformation_m: ArrayLike) -> FloatArray:
        """Flesh force at E* = 1 Pa for a plate-to-plate deformation D: two Hertz contacts with the pit correction."""
        delta = 0.5 * np.clip(np.asarray(deformation_m, float), 0.0, None)
        chi = np.sqrt(self.equivalent_radius_m * delta) / self._arr(self.material.flesh_thickness_m)
        ratio = delta / self._unit_indentation
        return ratio * np.sqrt(ratio) * _thin_layer_factor(chi)  # ratio^1.5, no SIMD pow

    def damage(self, peak_deformation_m: ArrayLike) -> FloatArray:
        """Fraction of load-bearing capacity lost at a given peak deformation (0 intact, towards 1 crushed)."""
        m = self.material
        d_peak = np.asarray(peak_deformation_m, float)
        d_y, d_ll, d_r = self.bioyield_deformation_m, self.linear_limit_deformation_m, self.rupture_deformation_m
        at_yield = _incipient_damage_at_yield(self._arr(m.linear_limit_fraction))
        incipient = at_yield * (np.clip(d_peak - d_ll, 0.0, None) / (d_y - d_ll)) ** 2
        past_yield = np.clip(d_peak - d_y, 0.0, None)
        drop = self._arr(m.post_yield_drop) * (1.0 - exact.exp(-past_yield / (_POST_YIELD_WIDTH * d_y)))
        past_rupture = np.clip(d_peak - d_r, 0.0, None)
        rupture = self._arr(m.rupture_drop) * (1.0 - exact.exp(-past_rupture / (_RUPTURE_WIDTH * d_y)))
        intact = np.where(d_peak < d_y, 1.0 - incipient, (1.0 - at_yield) * (1.0 - drop)) * (1.0 - rupture)
        return 1.0 - intact

    def permanent_set_m(self, peak_deformation_m: ArrayLike) -> FloatArray:
        """Plastic set left by a peak deformation, below and above bioyield."""
        m = self.material
        d_peak = np.asarray(peak_deformation_m, float)
        d_y = self.bioyield_deformation_m
        return self._arr(m.set_fraction) * np.minimum(d_peak, d_y) + self._arr(m.plastic_fraction) * np.clip(
            d_peak - d_y, 0.0, None
        )

    def quasi_static_force_n(self, deformation_m: ArrayLike) -> FloatArray:
        """Plate force of a first, slow loading to D (N): the relaxed flesh and the skin, less the incipient damage."""
        d = np.clip(np.asarray(deformation_m, float), 0.0, None)
        flesh = self.e_star_relaxed_pa * self.unit_flesh_force_n(d)
        skin = self._arr(self.material.skin_stiffness_n_per_m) * d
        return (1.0 - self.damage(d)) * (flesh + skin)

    def ramp_force_n(self, deformation_m: ArrayLike, rate_m_s: float) -> FloatArray:
        """Plate force along a first loading at a constant rate, at each of the increasing deformations given
        (the viscoelastic curve a compression test records); leaves the fruit unloaded again."""
        grid = np.asarray(deformation_m, float)
        forces = np.empty((grid.size, self.n))
        self.reset()
        previous = 0.0
        for i, d in enumerate(grid):
            forces[i] = self.step(d, max((d - previous) / rate_m_s, 1e-9))
            previous = d
        self.reset()
        return forces

    # --- history ---------------------------------------------------------------------------------------------------

    def step(self, deformation_m: ArrayLike, dt_s: float) -> FloatArray:
        """Advance the history by dt with the plates at deformation D; return the plate force in N."""
        s = self._state
        m = self.material
        d = np.broadcast_to(np.clip(np.asarray(deformation_m, float), 0.0, None), (self.n,))
        loading = d >= s["peak_deformation_m"]
        s["peak_deformation_m"] = np.maximum(s["peak_deformation_m"], d)
        d_peak = s["peak_deformation_m"]
        s["peak_elastic_force_n"] = np.where(loading, self.unit_flesh_force_n(d), s["peak_elastic_force_n"])
        d_set = self.permanent_set_m(d_peak)
        unloaded_fraction = np.clip((d - d_set) / np.maximum(d_peak - d_set, 1e-12), 0.0, 1.0)
        unloaded_elastic = s["peak_elastic_force_n"] * unloaded_fraction * np.sqrt(unloaded_fraction)
        elastic = np.where(loading, s["peak_elastic_force_n"], unloaded_elastic)
        # Exact exponential integrator of h' = g' - h / tau for g linear over the step.
        tau = self._arr(m.relaxation_time_s)
        decay = exact.exp(-dt_s / tau)
        s["maxwell_force_n"] = s["maxwell_force_n"] * decay + (elastic - s["elastic_force_n"]) * tau / dt_s * (
            1 - decay
        )
        s["elastic_force_n"] = elastic
        s["loaded_time_s"] = s["loaded_time_s"] + np.where(d > 0.0, dt_s, 0.0)
        skin = self._arr(m.skin_stiffness_n_per_m) * d_peak * np.where(loading, 1.0, unloaded_fraction)
        flesh = self.e_star_relaxed_pa * elastic + self.e_star_maxwell_pa * s["maxwell_force_n"]
        force = (1.0 - self.damage(d_peak)) * (np.clip(flesh, 0.0, None) + skin)
        return np.where(d > 0.0, force, 0.0)

    def residual_deformation_m(self, time_since_release_s: float) -> FloatArray:
        """Residual plate-to-plate deformation L0 - L_after of the free fruit, `time_since_release_s` after unloading.

        Permanent set plus the viscoelastic part not yet recovered; the delayed part is the Maxwell arm's share of the
        elastic deformation, weighted by how long the fruit was loaded relative to its relaxation time (assumption).
        """
        s = self._state
        m = self.material
        d_peak = s["peak_deformation_m"]
        d_set = self.permanent_set_m(d_peak)
        ratio = self._arr(m.maxwell_modulus_ratio)
        crept = ratio / (1.0 + ratio) * (1.0 - exact.exp(-s["loaded_time_s"] / self._arr(m.relaxation_time_s)))
        delayed = crept * (d_peak - d_set) * exact.exp(-time_since_release_s / self._arr(m.retardation_time_s))
        return d_set + delayed
