"""Case builders: turn a resolved case description into the particles one rank owns.

Each builder is a :class:`Case` subclass that carries the keys of its own case-file section
(``SCHEMA``), the optional sections it reads (``SECTIONS``) and the keys of other sections it
derives (``DERIVED``), with ``domain()``, ``reference_scales()``, ``build(rank, slab)`` and
optional diagnostics and validation output. :data:`BUILDERS` is the one registry of builders;
``dsph.config`` resolves case files against it. Builders import ``dsph.schema``, never
``dsph.config``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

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

if TYPE_CHECKING:
    from dsph.config import Config

# the one registry: [case] builder = "<name>" -> the class that builds it
BUILDERS: dict[str, type[Case]] = {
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


def make_case(cfg: Config) -> Case:
    return BUILDERS[cfg.builder](cfg)


__all__ = ["BUILDERS", "Case", "InitialParticles", "make_case"]
