"""A fully periodic box of fluid with a prescribed initial velocity field.

u(x, 0) = mean + amplitude * Taylor-Green vortex + noise * hashed pseudo-random field.
Used for conservation checks, decomposition tests and the benchmark. The pseudo-random field is
a hash of the particle id, so every rank can make its own particles and the field does not
depend on the rank count.
"""

from __future__ import annotations

import numpy as np

from dsph.cases.base import Case, InitialParticles
from dsph.domain import Domain
from dsph.geometry.lattice import lattice_in_slab
from dsph.particles import FLUID
from dsph.schema import ConfigError, Key, non_negative, positive


def hashed_uniform(ids: np.ndarray, seed: int, stream: int) -> np.ndarray:
    """Uniform numbers in [0, 1) from (seed, stream, id) by the splitmix64 finaliser."""
    with np.errstate(over="ignore"):
        z = (ids.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
             + np.uint64((seed * 1000003 + stream) & 0xFFFFFFFFFFFFFFFF))
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)


class PeriodicBox(Case):
    SCHEMA = {
        "cells": Key("floats", [32.0, 32.0], "particles along each axis (whole numbers)"),
        "dx": Key("float", 0.01, "particle spacing dx_0 [m]", check=positive),
        "mean_velocity": Key("floats", None, "uniform velocity added everywhere [m/s]; "
                             "default zero", optional=True),
        "amplitude": Key("float", 0.0, "Taylor-Green vortex amplitude [m/s]", check=non_negative),
        "noise": Key("float", 0.0, "amplitude of a pseudo-random velocity field [m/s]",
                     check=non_negative),
        "seed": Key("int", 1, "seed of the pseudo-random field"),
        "fill": Key("floats", None, "fraction of the box, from its lower corner, that holds "
                    "fluid along each axis (the rest starts empty); default all", optional=True),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        cells = p["cells"]
        where = f"{cfg.source}: [periodic_box] cells"
        if len(cells) != self.dim or any(c != int(c) or c < 1 for c in cells):
            raise ConfigError(f"{where}: needs {self.dim} whole numbers >= 1, got {cells!r}")
        self.counts = tuple(int(c) for c in cells)
        mean = p["mean_velocity"] or [0.0] * self.dim
        if len(mean) != self.dim:
            raise ConfigError(f"{cfg.source}: [periodic_box] mean_velocity: needs {self.dim} "
                              f"entries, got {len(mean)}")
        self.mean = np.array(mean)
        fill = p["fill"] or [1.0] * self.dim
        if len(fill) != self.dim or not all(0 < f <= 1 for f in fill):
            raise ConfigError(f"{cfg.source}: [periodic_box] fill: needs {self.dim} fractions "
                              f"in (0, 1], got {fill!r}")
        self.fill = np.array(fill)

    @property
    def dx(self) -> float:
        return self.params["dx"]

    def domain(self) -> Domain:
        return Domain(lo=(0.0,) * self.dim, hi=tuple(c * self.dx for c in self.counts),
                      periodic=(True,) * self.dim)

    def reference_scales(self) -> tuple[float, float]:
        p = self.params
        u = float(np.linalg.norm(self.mean)) + p["amplitude"] + p["noise"]
        if u == 0.0 and self.cfg["sph"]["reference_velocity"] is None:
            raise ConfigError(f"{self.cfg.source}: [sph] reference_velocity: a fluid at rest "
                              f"has no velocity scale; set it (e.g. 1.0)")
        return u, float(min(self.counts)) * self.dx

    def build(self, rank: int, slab: tuple[float, float], axis: int) -> InitialParticles:
        ids, x = lattice_in_slab(self.counts, (0.0,) * self.dim, self.dx, axis, slab)
        inside = np.all(x < self.fill * np.array(self.counts) * self.dx, axis=1)
        ids, x = ids[inside], x[inside]
        p = self.params
        L = np.array(self.counts) * self.dx
        k = 2 * np.pi * x / L
        u = np.tile(self.mean, (len(ids), 1))
        if p["amplitude"]:
            a = p["amplitude"]
            if self.dim == 2:
                u[:, 0] += a * np.sin(k[:, 0]) * np.cos(k[:, 1])
                u[:, 1] -= a * np.cos(k[:, 0]) * np.sin(k[:, 1])
            else:
                u[:, 0] += a * np.sin(k[:, 0]) * np.cos(k[:, 1]) * np.cos(k[:, 2])
                u[:, 1] -= a * np.cos(k[:, 0]) * np.sin(k[:, 1]) * np.cos(k[:, 2])
        if p["noise"]:
            for a in range(self.dim):
                u[:, a] += p["noise"] * (2.0 * hashed_uniform(ids, p["seed"], a) - 1.0)
        kind = np.full(len(ids), FLUID)
        return InitialParticles(ids=ids, x=x, kind=kind, u=u, wall_u=np.zeros_like(x))
