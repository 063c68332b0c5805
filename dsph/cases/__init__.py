"""Case builders: turn a resolved case description into the particles one rank owns.

Each builder module declares the keys of its own case-file section and a class with
``domain()``, ``reference_scales()``, ``build(rank, slab)`` and optional diagnostics and
validation output.
"""

from __future__ import annotations

from dsph.cases import (
    capillary_rise,
    cavity,
    droplet,
    fibres,
    image,
    layered_flow,
    periodic_box,
    plane_channel,
    poiseuille,
    sphere_packing,
)
from dsph.cases.base import Case, InitialParticles

BUILDER_CLASSES: dict[str, type[Case]] = {
    "poiseuille": poiseuille.Poiseuille,
    "cavity": cavity.Cavity,
    "periodic_box": periodic_box.PeriodicBox,
    "sphere_packing": sphere_packing.SpherePackingFlow,
    "fibres": fibres.FibreFlow,
    "image": image.ImageFlow,
    "plane_channel": plane_channel.PlaneChannelFlow,
    "droplet": droplet.Droplet,
    "layered_flow": layered_flow.LayeredFlow,
    "capillary_rise": capillary_rise.CapillaryRise,
}


def make_case(cfg) -> Case:
    return BUILDER_CLASSES[cfg.builder](cfg)


__all__ = ["Case", "InitialParticles", "make_case", "BUILDER_CLASSES"]
