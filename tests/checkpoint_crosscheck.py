"""Manual cross-check that Python's safetensors reads an augur checkpoint (CI does not run it).

    AUGUR_CHECKPOINT_CROSSCHECK=/tmp/pcdt.augur cargo test -p augur --test train_e2e
    python3 tests/checkpoint_crosscheck.py /tmp/pcdt.augur
"""
import json, sys
from safetensors import safe_open

path = sys.argv[1]
with safe_open(path, framework="numpy") as f:
    meta = f.metadata()
    header = json.loads(meta["augur.checkpoint"])
    names = list(f.keys())
    total = sum(f.get_tensor(n).size for n in names)
    print(f"{path}: {len(names)} tensors, {total} values; plugin {header['plugin_id']} {header['plugin_version']}, "
          f"env {header['env_id']}, step {header['training_step']}")
    assert header["format"] == "augur-checkpoint/1"
