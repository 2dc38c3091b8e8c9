"""Make tests/data/format5/campaign.expected.json from campaign.mcap with the format-5 reader."""
import hashlib, json, struct, sys, dataclasses, subprocess
import numpy as np
import uavlog
from uavlog.archive import iter_encoded_runs


def run_digest(value) -> str:
    """sha256 of a canonical walk of a value: types, dataclass fields, array dtype/shape/flags/bytes, float bits."""
    h = hashlib.sha256()

    def walk(v):
        t = type(v)
        h.update(f"<{t.__module__}.{t.__qualname__}>".encode())
        if isinstance(v, np.ndarray):
            h.update(f"{v.dtype.str}{v.shape}{v.flags.writeable}".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, np.generic):
            h.update(v.dtype.str.encode() + v.tobytes())
        elif t is float:
            h.update(struct.pack("<d", v))
        elif v is None or t in (bool, int, str):
            h.update(repr(v).encode())
        elif t in (list, tuple):
            h.update(f"[{len(v)}]".encode())
            for x in v:
                walk(x)
        elif t is dict:
            h.update(f"{{{len(v)}}}".encode())
            for k, x in v.items():
                walk(k)
                walk(x)
        elif dataclasses.is_dataclass(v):
            for f in dataclasses.fields(v):
                h.update(f.name.encode())
                walk(getattr(v, f.name))
        else:
            raise TypeError(t)

    walk(value)
    return h.hexdigest()


def digest(messages):
    h = hashlib.sha256()
    for topic, data in messages:
        h.update(topic.encode() + b"\0" + data + b"\0")
    return h.hexdigest()


if __name__ == "__main__":
    path, command = sys.argv[1], sys.argv[2]
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    runs = list(uavlog.read_runs(path))
    out = {"written_by": commit, "command": command,
           "campaign": json.loads(json.dumps(uavlog.read_campaign(path), default=list)), "runs": []}
    for i, (run, enc) in enumerate(zip(runs, iter_encoded_runs(path))):
        msgs = [(t, d) for t, _, d in enc.messages]
        out["runs"].append({
            "run_id": run.run_id, "run_index": i, "found": bool(run.search.found),
            "path_length": run.search.length, "messages": len(msgs), "messages_sha256": digest(msgs),
            "run_sha256": run_digest(run),
            "rounding_safety": {a.trajectory.label: a.verdicts[("rounding", True)].ok for a in run.approaches},
            "exact_safety": {a.trajectory.label: a.verdicts[("exact", True)].ok for a in run.approaches},
            "iterations": {a.trajectory.label: a.trajectory.iterations for a in run.approaches},
            "metadata": enc.metadata,
        })
    json.dump(out, sys.stdout, indent=1)
    print()
