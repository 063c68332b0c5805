"""Snapshots: the XDMF index declares the types the HDF5 file holds."""

import xml.etree.ElementTree as ET

import h5py
import numpy as np
from mpi4py import MPI

from dsph.io.snapshots import read_snapshot, write_snapshot, write_xdmf


def test_xdmf_declares_the_number_type_and_precision_of_every_written_column(tmp_path):
    n, dim = 5, 3
    columns = {"id": np.arange(n, dtype=np.int64), "position": np.zeros((n, dim)),
               "velocity": np.ones((n, dim)), "pressure": np.zeros(n), "density": np.ones(n),
               "kind": np.zeros(n, dtype=np.int64), "phase": np.ones(n, dtype=np.int64)}
    write_snapshot(tmp_path / "snapshots" / "snap_00000000.h5", MPI.COMM_SELF,
                   {"time": 0.0}, columns)
    write_xdmf(tmp_path / "snapshots.xdmf", [(0.0, "snapshots/snap_00000000.h5", n, dim)])
    items = ET.parse(tmp_path / "snapshots.xdmf").getroot().iter("DataItem")
    declared = {item.text.split(":/")[1]: (item.get("NumberType"), int(item.get("Precision")))
                for item in items}
    assert set(declared) == set(columns)
    kinds = {"f": "Float", "i": "Int", "u": "UInt"}
    with h5py.File(tmp_path / "snapshots" / "snap_00000000.h5", "r") as f:
        written = {name: (kinds[f[name].dtype.kind], f[name].dtype.itemsize) for name in f}
    assert declared == written
    assert written["kind"] == written["phase"] == ("Int", 1)  # codes are stored as int8
    assert written["id"] == ("Int", 8)
    snap = read_snapshot(tmp_path / "snapshots" / "snap_00000000.h5")
    assert np.array_equal(snap["phase"], columns["phase"])
