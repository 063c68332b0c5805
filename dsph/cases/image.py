"""Flow through a segmented image (2D PNG/TIFF, 3D npy/raw/multi-page TIFF; 0 pore, 1 solid),
geometry from `dsph.geometry.image`, flow and permeability from `dsph.cases.porous_flow`."""

from __future__ import annotations

from pathlib import Path

from dsph.cases.porous_flow import PorousFlow
from dsph.geometry.image import FORMATS, SegmentedImage, load_segmented
from dsph.geometry.microstructure import GeometryError
from dsph.schema import ConfigError, Key, positive


class ImageFlow(PorousFlow):
    SCHEMA = {
        "path": Key("str", "", "the segmented image (.png, .tif, .tiff, .npy, .raw); a relative "
                    "path is taken from the case file's directory"),
        "voxel_size": Key("float", 1e-6, "edge of one voxel [m]", check=positive),
        "refinement": Key("int", 1, "particles per voxel edge (dx = voxel_size / refinement)",
                          check=positive),
        "shape": Key("floats", None, "voxels per axis of a .raw file (x first)", optional=True),
        "dtype": Key("str", "uint8", "numpy dtype of a .raw file",
                     choices=("uint8", "int8", "uint16", "int16", "int32", "float32", "float64")),
        "threshold": Key("float", None, "solid where value >= threshold; default: the image "
                         "must hold only 0 and 1", optional=True),
        "length_scale": Key("float", None, "microscopic length for Re and k / D^2 [m]; default "
                            "4 phi / specific surface from the voxel faces", optional=True,
                            check=positive),
    }

    def __init__(self, cfg) -> None:
        super().__init__(cfg)
        p = self.params
        where = f"{cfg.source}: [image]"
        if not p["path"]:
            raise ConfigError(f"{where} path: name the segmented image file")
        path = Path(p["path"])
        if not path.is_absolute() and Path(cfg.source).is_file():
            path = Path(cfg.source).resolve().parent / path
        if path.is_dir():
            raise ConfigError(f"{where} path: {path} is a directory; name the image file in it "
                              f"({', '.join(FORMATS)})")
        shape = None
        if p["shape"] is not None:
            if any(v != int(v) or v < 1 for v in p["shape"]):
                raise ConfigError(f"{where} shape: voxel counts must be positive integers, got "
                                  f"{p['shape']}")
            shape = tuple(int(v) for v in p["shape"])
        try:
            solid = load_segmented(path, shape=shape, dtype=p["dtype"], threshold=p["threshold"])
            geometry = SegmentedImage(solid, p["voxel_size"], p["length_scale"], str(path))
        except GeometryError as err:
            raise ConfigError(f"{where} {err}") from None
        if solid.ndim != self.dim:
            raise ConfigError(f"{where} path: {path} is a {solid.ndim}D image; set [case] dim "
                              f"= {solid.ndim}")
        self._set_geometry(geometry, p["voxel_size"] / p["refinement"])
