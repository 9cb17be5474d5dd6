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
"""

import dataclasses

import numpy as np

from ..aero._atmosphere import isa
from ..aero._gust import reference_gust_velocity_eas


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
