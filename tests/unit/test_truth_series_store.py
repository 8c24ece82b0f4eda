"""Truth series: noise-like arrays are stored undeflated (deflating them costs CPU for a few
per cent), regular ones deflated, and np.load gives every array back exactly (issue 24.3)."""
import zipfile

import numpy as np

from hipcal_ros.sim.truth import TruthWriter


def test_noise_stored_regular_deflated_both_exact(tmp_path):
    writer = TruthWriter(tmp_path)
    noise = np.random.default_rng(1).normal(size=(20_000, 3))
    steady = np.full(60_000, 0.25)
    small = np.arange(10, dtype=np.int64)
    writer.series(noise=noise, steady=steady, small=small)
    writer.close()
    path = tmp_path / "series" / "chunk_00000.npz"
    kinds = {i.filename: i.compress_type for i in zipfile.ZipFile(path).infolist()}
    assert kinds == {"noise.npy": zipfile.ZIP_STORED, "steady.npy": zipfile.ZIP_DEFLATED,
                     "small.npy": zipfile.ZIP_DEFLATED}
    loaded = np.load(path)
    for name, value in (("noise", noise), ("steady", steady), ("small", small)):
        assert loaded[name].dtype == value.dtype and np.array_equal(loaded[name], value)
