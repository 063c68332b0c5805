"""Creeping flow through a periodic cubic sphere packing (thesis §4.3): one unit cell of side L,
periodic on every face, spheres as wall ghost particles, driven by a body acceleration g e_x.
Permeability and the rest as in `dsph.cases.porous_flow`; Carman-Kozeny
k_CK = D^2 phi^3 / (180 (1 - phi)^2) is reported next to it.
"""

from __future__ import annotations

from dsph.cases.porous_flow import PorousFlow
from dsph.geometry.sphere_packing import LATTICES, PackingError, SpherePacking
from dsph.schema import ConfigError, Key, at_least, positive


class SpherePackingFlow(PorousFlow):
    SCHEMA = {
        "lattice": Key("str", "sc", "cubic lattice of the spheres", choices=LATTICES),
        "porosity": Key("float", 0.476, "pore volume fraction phi; the sphere diameter follows "
                        "from Table 4.1", check=lambda v: None if 0 < v < 1 else
                        "must lie strictly between 0 and 1"),
        "length": Key("float", 1e-3, "unit-cell side L [m]", check=positive),
        "resolution": Key("int", 30, "particles along a cell side, L / dx",
                          check=at_least(8)),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        if self.dim != 3:
            raise ConfigError(f"{cfg.source}: [case] dim: sphere packings are 3D; set dim = 3")
        try:
            geometry = SpherePacking(p["lattice"], p["porosity"], p["length"])
        except PackingError as err:
            raise ConfigError(f"{cfg.source}: [sphere_packing] porosity: {err}") from None
        self._set_geometry(geometry, p["length"] / p["resolution"])
