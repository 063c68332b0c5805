"""Particle geometry: lattices now; sphere and fibre packings and image import to come."""
