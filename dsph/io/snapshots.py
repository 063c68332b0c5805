"""Snapshots written collectively by all ranks with h5py's ``mpio`` driver.

Layout (DESIGN.md, "Contracts"): ``OUT/snapshots/snap_<step:08d>.h5`` with root attributes
``time, step, dim, dx, h, kernel``, ``kind_codes`` and ``phase_codes`` (what the integer
codes mean, in words), ``fluid_phases`` and ``solid_phase`` (the phase code of the solid) and
one row per particle in ``id, position, velocity, pressure, density, kind, phase``;
``OUT/snapshots.xdmf`` indexes the series for ParaView.
Each rank writes its own rows at an offset given by an exclusive prefix sum of the counts.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from mpi4py import MPI

if TYPE_CHECKING:  # h5py is imported where a file is opened: `dsph check` opens none
    import h5py

# the type of every snapshot column: written as these, declared as these in the XDMF
COLUMN_TYPES: dict[str, np.dtype] = {
    "id": np.dtype(np.int64), "position": np.dtype(np.float64),
    "velocity": np.dtype(np.float64), "pressure": np.dtype(np.float64),
    "density": np.dtype(np.float64), "kind": np.dtype(np.int8), "phase": np.dtype(np.int8),
}


def open_parallel(path: Path, mode: str, comm: MPI.Comm) -> h5py.File:
    """An HDF5 file opened by every rank of comm (mpio when h5py has MPI)."""
    import h5py

    if h5py.get_config().mpi:
        return h5py.File(path, mode, driver="mpio", comm=comm)
    if comm.Get_size() > 1:
        raise RuntimeError("h5py was built without MPI; parallel output needs it "
                           "(run tools/setup.sh)")
    return h5py.File(path, mode)


def write_rows(f: h5py.File, comm: MPI.Comm, columns: dict[str, np.ndarray]) -> None:
    """Create one dataset per column (global length) and write this rank's rows."""
    import h5py

    n = next(iter(columns.values())).shape[0]
    offset = comm.exscan(n) or 0
    total = comm.allreduce(n)
    for name, data in columns.items():
        data = np.ascontiguousarray(data)
        dset = f.create_dataset(name, shape=(total,) + data.shape[1:], dtype=data.dtype)
        if not h5py.get_config().mpi:
            dset[offset:offset + n] = data
        elif n > 0:
            with dset.collective:
                dset[offset:offset + n] = data
        else:
            _write_nothing_collectively(dset, data)


def _write_nothing_collectively(dset: h5py.Dataset, data: np.ndarray) -> None:
    """A rank without rows must still join the collective write, or the others wait for it
    forever; h5py's slicing skips empty selections, so go to the low-level call."""
    import h5py

    fspace = dset.id.get_space()
    fspace.select_none()
    buf = np.zeros((1,) + data.shape[1:], dtype=data.dtype)
    mspace = h5py.h5s.create_simple(buf.shape)
    mspace.select_none()
    dxpl = h5py.h5p.create(h5py.h5p.DATASET_XFER)
    dxpl.set_dxpl_mpio(h5py.h5fd.MPIO_COLLECTIVE)
    dset.id.write(mspace, fspace, buf, dxpl=dxpl)


def write_snapshot(path: Path, comm: MPI.Comm, attrs: dict, columns: dict[str, np.ndarray]
                   ) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    typed = {name: np.asarray(data, dtype=COLUMN_TYPES.get(name)) for name, data in
             columns.items()}
    with open_parallel(path, "w", comm) as f:
        for k, v in attrs.items():
            f.attrs[k] = v
        write_rows(f, comm, typed)


def write_xdmf(path: Path, entries: list[tuple[float, str, int, int]]) -> None:
    """XDMF temporal collection over snapshots: (time, relative h5 path, n particles, dim)."""
    grids = []
    pos_type, pos_prec = _xdmf_type(COLUMN_TYPES["position"])
    for t, rel, n, dim in entries:
        geom = "XYZ" if dim == 3 else "XY"
        attrs = []
        for name, width in (("velocity", dim), ("pressure", 1), ("density", 1), ("kind", 1),
                            ("id", 1), ("phase", 1)):
            atype = "Vector" if width > 1 else "Scalar"
            dims = f"{n} {width}" if width > 1 else f"{n}"
            numtype, prec = _xdmf_type(COLUMN_TYPES[name])
            attrs.append(
                f'        <Attribute Name="{name}" AttributeType="{atype}" Center="Node">\n'
                f'          <DataItem Dimensions="{dims}" NumberType="{numtype}" '
                f'Precision="{prec}" Format="HDF">{rel}:/{name}</DataItem>\n'
                f'        </Attribute>')
        grids.append(
            f'      <Grid Name="particles" GridType="Uniform">\n'
            f'        <Time Value="{t!r}"/>\n'
            f'        <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>\n'
            f'        <Geometry GeometryType="{geom}">\n'
            f'          <DataItem Dimensions="{n} {dim}" NumberType="{pos_type}" '
            f'Precision="{pos_prec}" '
            f'Format="HDF">{rel}:/position</DataItem>\n'
            f'        </Geometry>\n' + "\n".join(attrs) + "\n      </Grid>")
    text = ('<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n  <Domain>\n'
            '    <Grid Name="series" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids) + "\n    </Grid>\n  </Domain>\n</Xdmf>\n")
    tmp = path.with_suffix(".xdmf.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _xdmf_type(dtype: np.dtype) -> tuple[str, int]:
    """XDMF NumberType and Precision (bytes) of a numpy type."""
    kinds = {"f": "Float", "i": "Int", "u": "UInt"}
    return kinds[dtype.kind], dtype.itemsize


def read_snapshot(path: Path) -> dict[str, np.ndarray]:
    """Serial reader for post-processing and tests: datasets plus attrs under 'attrs'."""
    import h5py

    with h5py.File(path, "r") as f:
        out = {k: f[k][...] for k in f.keys()}
        out["attrs"] = dict(f.attrs)
    return out
