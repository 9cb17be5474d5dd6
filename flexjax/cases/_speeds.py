"""Design speeds over altitude (CS 25.335) and the gust velocities at them
(CS 25.341(a)).

An aircraft's design cruise speed is given as an equivalent airspeed `V_C`
below a Mach limit `M_C`; at altitude `h` the true airspeed is the lower of
the two, `V_C(h) = min(V_C,EAS sqrt(rho_0 / rho(h)), M_C a(h))`, the
crossover altitude being where both agree. The design dive speed follows
with the margins of CS 25.335(b):

- (b)(1): `V_C / M_C` not above 0.8 `V_D / M_D`, so by default
  `V_D,EAS = 1.25 V_C,EAS`;
- (b)(2): the Mach margin from the upset manoeuvres, typically 0.05 to
  0.07; flexjax's default is `M_D = M_C + 0.07` unless a `md` is given
  (a rational analysis may give less: pass it).

Gusts (CS 25.341(a)(5)): the reference gust velocity `U_ref` applies at
`V_C`; at `V_D` it is half of it.

The low design speeds follow from the stall speed `V_S1 = sqrt(2 m g0 /
(rho_0 S C_L,max))` (EAS, flaps retracted) of each mass:

- `V_A` (CS 25.335(c)), the design manoeuvring speed: at least `V_S1
  sqrt(n)` with the limit manoeuvring load factor `n` (2.5 for a transport),
  not above `V_C`;
- `V_B` (CS 25.335(d)), the design speed for maximum gust intensity: at
  least the speed at which the gust of `U_ref` at `V_C` brings the aircraft
  to `C_L,max`, `V_S1 sqrt(1 + K_g rho_0 U_ref V_C a / (2 m g0 / S))`
  (the rule's `498 w` is `2 m g0 / S / rho_0` in feet, knots and pounds),
  with the gust alleviation factor `K_g = 0.88 mu / (5.3 + mu)`, `mu = 2 (m
  g0 / S) / (rho c a g0)` at the altitude; not above `V_C`.

`C_L,max` and the lift slope `a` [1/rad] are the aircraft's (the panels do
not stall): `low_speeds` takes them as arguments.
"""

import dataclasses

import numpy as np

from .._dynamics._eom import STANDARD_GRAVITY
from ..aero._atmosphere import isa
from ..aero._gust import reference_gust_velocity_eas

_density = np.vectorize(lambda h: float(isa(float(h)).density), otypes=[float])  # ISA [kg/m^3]


@dataclasses.dataclass(frozen=True)
class DesignSpeeds:
    """Design cruise and dive speeds of an aircraft.

    **Arguments:** `vc_eas_m_s` [m/s EAS] and `mc` of the design cruise speed;
    `vd_eas_m_s` and `md` of the dive speed (defaults from the margins of
    CS 25.335(b), see module docs).
    """

    vc_eas_m_s: float
    mc: float
    vd_eas_m_s: float | None = None
    md: float | None = None

    def __post_init__(self):
        if not (self.vc_eas_m_s > 0 and 0 < self.mc < 1):
            raise ValueError(f"DesignSpeeds: vc_eas_m_s = {self.vc_eas_m_s}, mc = {self.mc}: give V_C > 0 m/s "
                             "EAS and 0 < M_C < 1")
        vd = 1.25 * self.vc_eas_m_s if self.vd_eas_m_s is None else self.vd_eas_m_s
        md = self.mc + 0.07 if self.md is None else self.md
        if vd < self.vc_eas_m_s or md < self.mc:
            raise ValueError(f"DesignSpeeds: V_D = {vd} m/s EAS, M_D = {md} must not be below V_C, M_C")
        object.__setattr__(self, "vd_eas_m_s", float(vd))
        object.__setattr__(self, "md", float(md))

    @staticmethod
    def _tas(eas, mach, altitude_m):
        def one(h):
            a = isa(float(h))
            return min(eas * np.sqrt(float(isa(0.0).density) / float(a.density)), mach * float(a.speed_of_sound))

        return np.vectorize(one, otypes=[float])(altitude_m)

    def vc(self, altitude_m):
        """`V_C` at `altitude_m` [m/s true airspeed]."""
        return self._tas(self.vc_eas_m_s, self.mc, altitude_m)

    def vd(self, altitude_m):
        """`V_D` at `altitude_m` [m/s true airspeed]."""
        return self._tas(self.vd_eas_m_s, self.md, altitude_m)

    def mach(self, speed: str, altitude_m):
        """Mach number of `speed` ("VC" or "VD") at `altitude_m`."""
        v = {"VC": self.vc, "VD": self.vd}[speed](altitude_m)
        return v / np.vectorize(lambda h: float(isa(float(h)).speed_of_sound), otypes=[float])(altitude_m)

    def gust_reference_eas(self, speed: str, altitude_m):
        """`U_ref` [m/s EAS] of CS 25.341(a)(5) at `speed` ("VC": the table;
        "VD": half of it)."""
        factor = {"VC": 1.0, "VD": 0.5}[speed]
        return factor * np.asarray(reference_gust_velocity_eas(np.asarray(altitude_m, float)))



def stall_speed_eas(mass_kg, area_m2, cl_max, load_factor=1.0):
    """`V_S` [m/s EAS] at `load_factor`: `sqrt(2 n m g0 / (rho_0 S C_L,max))`."""
    rho0 = float(isa(0.0).density)
    return np.sqrt(2.0 * load_factor * np.asarray(mass_kg, float) * STANDARD_GRAVITY / (rho0 * area_m2 * cl_max))


def gust_alleviation_factor(mass_kg, area_m2, chord_m, lift_slope, altitude_m):
    """`K_g = 0.88 mu / (5.3 + mu)`, `mu = 2 (m g0 / S) / (rho c a g0)` (CS 25.341, 25.335(d))."""
    rho = _density(altitude_m)
    mu = 2.0 * np.asarray(mass_kg, float) / (area_m2 * rho * chord_m * lift_slope)
    return 0.88 * mu / (5.3 + mu)


def low_speeds(speeds: DesignSpeeds, mass_kg, area_m2, chord_m, *, cl_max: float, lift_slope: float,
               altitude_m=0.0, load_factor: float = 2.5) -> dict:
    """`V_S1`, `V_A` and `V_B` [m/s EAS] of CS 25.335(c), (d) at `mass_kg`
    and `altitude_m` (module docs), each `V_A`, `V_B` not above `V_C`, and
    their true airspeeds (`*_tas`). `cl_max`: the clean maximum lift
    coefficient; `lift_slope` [1/rad]: the aircraft's `C_L,alpha`;
    `load_factor`: the positive limit manoeuvring load factor."""
    if not (cl_max > 0 and lift_slope > 0 and area_m2 > 0 and chord_m > 0):
        raise ValueError(f"low_speeds: cl_max = {cl_max}, lift_slope = {lift_slope}, area_m2 = {area_m2}, "
                         f"chord_m = {chord_m}: all must be > 0")
    altitude_m = np.asarray(altitude_m, float)
    vs1 = stall_speed_eas(mass_kg, area_m2, cl_max)
    rho0 = float(isa(0.0).density)
    ratio = np.sqrt(rho0 / _density(altitude_m))  # TAS per EAS
    vc = speeds.vc(altitude_m) / ratio
    va = np.minimum(vs1 * np.sqrt(load_factor), vc)
    k_g = gust_alleviation_factor(mass_kg, area_m2, chord_m, lift_slope, altitude_m)
    u_ref = speeds.gust_reference_eas("VC", altitude_m)
    wing_loading = np.asarray(mass_kg, float) * STANDARD_GRAVITY / area_m2
    vb = np.minimum(vs1 * np.sqrt(1.0 + k_g * rho0 * u_ref * vc * lift_slope / (2.0 * wing_loading)), vc)
    return {"vs1_eas": vs1, "va_eas": va, "vb_eas": vb, "vc_eas": vc, "k_g": k_g,
            "va_tas": va * ratio, "vb_tas": vb * ratio}
