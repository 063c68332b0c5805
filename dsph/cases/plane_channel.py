"""Body-force driven flow between two plates a distance H apart, as a porous medium: the
permeability of the slot is H^2 / 12 (plane Poiseuille flow, q = g H^2 / (12 nu)). The
simplest check of the porous-flow machinery (`dsph.cases.porous_flow`) against a closed form.
"""

from __future__ import annotations

from dsph.cases.porous_flow import PorousFlow
from dsph.geometry.microstructure import PlaneChannel
from dsph.schema import Key, at_least, positive


class PlaneChannelFlow(PorousFlow):
    SCHEMA = {
        "width": Key("float", 1e-3, "plate separation H [m]", check=positive),
        "resolution": Key("int", 20, "particles across the gap, H / dx",
                          check=at_least(4)),
        "columns": Key("int", 8, "particle columns along each periodic axis",
                       check=at_least(1)),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        dx = p["width"] / p["resolution"]
        shell = self.wall_layers() * dx
        self._set_geometry(PlaneChannel(p["width"], p["columns"] * dx, self.dim, shell), dx)

    def permeability_exact(self) -> float:
        return self.params["width"] ** 2 / 12.0

    def extra_summary(self) -> dict[str, float]:
        return {"permeability_exact": self.permeability_exact()}
