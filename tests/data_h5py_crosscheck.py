#!/usr/bin/env python3
"""Manual cross-check (not needed by CI): h5py reads the files augur's writers produce.

    AUGUR_H5PY_CROSSCHECK_DIR=/tmp/xc cargo test -p augur --test data_d4rl crosscheck
    python3 tests/data_h5py_crosscheck.py /tmp/xc
"""
import json, sys
import h5py
import numpy as np

d = sys.argv[1]
n = 23
i = np.arange(n, dtype=np.float32)
obs = np.stack([i * np.float32(0.25), -i, np.float32(1.0) / (i + np.float32(1.0))], axis=1)
rewards = 0.1 * np.arange(n, dtype=np.float64) + 1e-12
term = np.arange(n) % 4 == 1
tout = np.arange(n) % 5 == 4

with h5py.File(f"{d}/d4rl.hdf5", "r") as f:
    print("d4rl keys:", sorted(f.keys()), sorted(f["infos"].keys()))
    for k in ["observations", "actions", "rewards", "terminals", "timeouts", "infos/goal", "infos/qpos"]:
        ds = f[k]
        print(f"  {k}: shape {ds.shape} dtype {ds.dtype} chunks {ds.chunks} compression {ds.compression}")
    assert f["observations"].dtype == np.float32 and f["observations"].compression == "gzip"
    assert np.array_equal(f["observations"][:], obs)
    assert f["rewards"].dtype == np.float64 and np.array_equal(f["rewards"][:], rewards)
    assert f["terminals"].dtype == np.bool_, f["terminals"].dtype
    assert f["timeouts"].dtype == np.bool_
    assert np.array_equal(f["terminals"][:], term) and np.array_equal(f["timeouts"][:], tout)
    assert np.array_equal(f["infos/qpos"][:], obs)

with open(f"{d}/minari/metadata.json") as m:
    assert json.load(m)["dataset_id"] == "crosscheck-v0"
with h5py.File(f"{d}/minari/data/main_data.hdf5", "r") as f:
    eps = sorted(f.keys(), key=lambda s: int(s.split("_")[1]))
    print("minari groups:", eps, "attrs:", dict(f[eps[0]].attrs))
    got = np.concatenate([f[e]["observations"][:-1] for e in eps])
    assert np.array_equal(got, obs)
    assert np.array_equal(np.concatenate([f[e]["rewards"][:] for e in eps]), rewards)
    assert f[eps[0]]["terminations"].dtype == np.bool_
    assert int(f[eps[1]].attrs["total_steps"]) == f[eps[1]]["actions"].shape[0]
print("h5py cross-check OK")
