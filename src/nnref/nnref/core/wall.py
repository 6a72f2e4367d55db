"""The environment: a stiff, frictionless wall normal to x (paper Sec. V-A, Fig. 3)."""

from dataclasses import dataclass
import math

from nnref.core.kernel import kernel
from nnref.core.schema import check, param

PROFILES = ('flat', 'sloped', 'sinusoidal')


@dataclass(frozen=True)
class Wall:
    """Elastic wall whose surface is x = s(y); the robot is on the side x < s(y).

    Profiles of the surface s(y):
    - 'flat':        s(y) = position
    - 'sloped':      s(y) = position + slope * y
    - 'sinusoidal':  s(y) = position + amplitude * sin(2 pi y / wavelength)

    Contact force F_e = K_e * d * n with the penetration along the surface normal
    d = (x - s(y)) / sqrt(1 + s'(y)^2) and the unit normal n = (1, -s'(y)) / sqrt(1 + s'(y)^2),
    zero out of contact (d <= 0). For the flat wall this is F_e = (K_e (x - position), 0), the
    paper's F_e = -K_e E with E = X_e - X (eq. 6). F_e is the force the tool exerts on the wall;
    the wall pushes back on the tool with -F_e.

    Attributes
    ----------
    position: x of the surface at y = 0 [m].
    stiffness: K_e [N/m], paper: 10,000 N/m (unknown to the controller).
    profile, slope [-], amplitude [m], wavelength [m]: see above.

    """

    position: float = param(0.5, 'wall surface x at y = 0', unit='m', low=-10.0, high=10.0)
    stiffness: float = param(10000.0, 'wall stiffness K_e', unit='N/m', low=0.0, open_low=True,
                             high=1e9)
    profile: str = param('flat', 'wall surface shape', choices=PROFILES)
    slope: float = param(0.0, "slope dx/dy of a 'sloped' wall", low=-100.0, high=100.0)
    amplitude: float = param(0.0, "amplitude of a 'sinusoidal' wall", unit='m', low=0.0,
                             high=1.0)
    wavelength: float = param(0.2, "wavelength of a 'sinusoidal' wall", unit='m', low=0.0,
                              open_low=True, high=1e9)

    def __post_init__(self):
        """Validate the wall data (a slope or an amplitude needs its profile)."""
        check(self)
        if self.slope != 0.0 and self.profile != 'sloped':
            raise ValueError(f"Wall.slope = {self.slope} needs profile 'sloped' "
                             f'(got {self.profile!r})')
        if self.amplitude != 0.0 and self.profile != 'sinusoidal':
            raise ValueError(f"Wall.amplitude = {self.amplitude} needs profile 'sinusoidal' "
                             f'(got {self.profile!r})')

    def kernel_params(self):
        """Return (index in PROFILES, position, stiffness, slope, amplitude, wavelength)."""
        return (float(PROFILES.index(self.profile)), float(self.position), float(self.stiffness),
                float(self.slope), float(self.amplitude), float(self.wavelength))

    def surface(self, y):
        """Return (s(y), s'(y)): the wall's x position and its slope at height y."""
        return surface(self.kernel_params(), y)

    def contact_force(self, x, y):
        """Return the force (F_x, F_y) [N] the tool at (x, y) exerts on the wall."""
        return contact_force(self.kernel_params(), x, y)

    def potential_energy(self, x, y):
        """Return the elastic energy K_e d^2 / 2 stored in the wall [J] (flat and sloped)."""
        s, ds = self.surface(y)
        gap = max(0.0, x - s)
        return 0.5 * self.stiffness * gap * gap / (1.0 + ds * ds)


@kernel
def surface(w, y):
    """Return (s(y), s'(y)) of the wall ``w`` (``Wall.kernel_params``) at height y."""
    profile, position, _, slope, amplitude, wavelength = w
    if profile == 0.0:
        return position, 0.0
    if profile == 1.0:
        return position + slope * y, slope
    k = 2.0 * math.pi / wavelength
    return position + amplitude * math.sin(k * y), amplitude * k * math.cos(k * y)


@kernel
def contact_force(w, x, y):
    """Return F_e (F_x, F_y) [N] of the tool at (x, y) on the wall ``w``: the contact law, once."""
    s, ds = surface(w, y)
    gap = x - s
    if gap <= 0.0:
        return 0.0, 0.0
    if ds == 0.0:
        return w[2] * gap, 0.0
    inv_norm2 = 1.0 / (1.0 + ds * ds)
    magnitude = w[2] * gap * inv_norm2  # K_e * d / |(1, -s')|
    return magnitude, -magnitude * ds
